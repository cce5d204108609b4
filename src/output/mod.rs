//! Writing a trial's results: `summary.json`, `trajectory.csv`, `goals.csv`, `map.png` and the
//! final map as a map_server map (`map.yaml`, `map.pgm`); the summary as text lines.
//! Every file is written to a temporary name and renamed into place, so an interrupted run never
//! leaves a half-written file where a complete one was.

mod map_file;
mod map_image;
mod run_dir;
mod summary_text;
mod trial_files;

pub use map_file::{
    PGM_FREE, PGM_OCCUPIED, PGM_UNKNOWN, YAML_FREE_THRESH, YAML_OCCUPIED_THRESH, grid_pgm, grid_yaml,
    map_pgm, map_yaml,
};
pub use map_image::{MapImage, render_map};
pub use run_dir::{RUNS_DIR, default_run_dir};
pub use summary_text::{start_line, status_line, summary_lines};
pub(crate) use trial_files::write_atomically;
pub use trial_files::{MAP_PGM_FILE, MAP_YAML_FILE, OutputError, tum_trajectory, write_trial_outputs};

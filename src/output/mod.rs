//! Writing a trial's results: `summary.json`, `trajectory.csv`, `goals.csv` and `map.png`.
//! Every file is written to a temporary name and renamed into place, so an interrupted run never
//! leaves a half-written file where a complete one was.

mod map_image;
mod trial_files;

pub use map_image::{MapImage, render_map};
pub(crate) use trial_files::write_atomically;
pub use trial_files::{OutputError, tum_trajectory, write_trial_outputs};

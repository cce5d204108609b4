//! Trial configuration, file → raw → resolved: [`TrialFile`] is what a TOML file (or the CLI)
//! says, every key optional and unknown keys rejected; [`TrialConfig`] is the validated result, with
//! every default a named constant that cites its source.

mod localization_section;
mod trial_config;
mod trial_file;
mod trial_file_read;
mod trial_overrides;

pub use trial_config::{ConfigError, SIM_TIME_CAP_DEFAULT_S, TICK_DT_DEFAULT_S, TrialConfig};
pub use trial_file::{
    DriveSection, ExplorerSection, LaserSection, MapSection, OdometrySection, StartValue, TrialFile,
    TrialSection,
};
pub use trial_file_read::TrialFileError;
pub use trial_overrides::{OverrideError, TrialOverrides};

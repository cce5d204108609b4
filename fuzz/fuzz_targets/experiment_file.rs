//! An experiment file and a trial configuration file, as TOML text: parsing and resolving give a
//! plan or an error value naming what is wrong; a panic or an abort is a finding.
#![no_main]

use explore::config::{TrialConfig, TrialFile};
use explore::experiment::{Experiment, ExperimentFile};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(file) = ExperimentFile::from_toml(&text) {
        let _ = Experiment::resolve(&file, String::new(), Path::new("/nonexistent"));
    }
    if let Ok(file) = TrialFile::from_toml(&text) {
        let _ = TrialConfig::resolve(&file);
    }
});

//! [`TrialOverrides`]: what `explore run`'s flags put over a trial file, at the raw stage (a flag
//! wins over the file's key; the result is resolved and checked as a file's would be).

use super::TrialFile;
use crate::nodes::LocalizationMode;

/// The trial keys `explore run` takes as flags; `None` leaves the file's value.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrialOverrides {
    /// `--world`: `trial.world`.
    pub world: Option<String>,
    /// `--strategy`: `trial.strategy`.
    pub strategy: Option<String>,
    /// `--localization`: `localization.mode`.
    pub localization: Option<LocalizationMode>,
    /// `--seed`: `trial.seed`.
    pub seed: Option<u64>,
    /// `--sim-time-cap-s`: `trial.sim_time_cap_s`.
    pub sim_time_cap_s: Option<f64>,
    /// `--samples`: `dt.samples`.
    pub samples: Option<usize>,
    /// `--lambda`: `dt.lambda`.
    pub lambda: Option<f64>,
}

/// A flag's value that no trial can take, named by the flag.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OverrideError {
    #[error("--sim-time-cap-s must be a positive number of seconds, got {0}")]
    SimTimeCap(f64),
    #[error("--samples must be at least 1, got 0")]
    NoSamples,
    #[error("--lambda must be a non-negative number, got {0}")]
    Lambda(f64),
}

impl TrialOverrides {
    /// Puts each given value over `file`'s; on an error `file` is left as it was.
    pub fn apply_to(&self, file: &mut TrialFile) -> Result<(), OverrideError> {
        if let Some(cap) = self.sim_time_cap_s.filter(|c| !(c.is_finite() && *c > 0.0)) {
            return Err(OverrideError::SimTimeCap(cap));
        }
        if self.samples == Some(0) {
            return Err(OverrideError::NoSamples);
        }
        if let Some(l) = self.lambda.filter(|l| !(l.is_finite() && *l >= 0.0)) {
            return Err(OverrideError::Lambda(l));
        }
        let t = &mut file.trial;
        t.world = self.world.clone().or(t.world.take());
        t.strategy = self.strategy.clone().or(t.strategy.take());
        t.seed = self.seed.or(t.seed);
        t.sim_time_cap_s = self.sim_time_cap_s.or(t.sim_time_cap_s);
        if let Some(mode) = self.localization {
            file.localization.mode = Some(mode.as_str().to_owned());
        }
        file.dt.samples = self.samples.or(file.dt.samples);
        file.dt.lambda = self.lambda.or(file.dt.lambda);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flag_wins_over_the_file_and_an_absent_one_keeps_it() {
        let mut file =
            TrialFile::from_toml("[trial]\nworld = \"hospital\"\nseed = 4\n[dt]\nlambda = 0.5\n").unwrap();
        let flags = TrialOverrides {
            seed: Some(9),
            localization: Some(LocalizationMode::Truth),
            samples: Some(20),
            ..TrialOverrides::default()
        };
        flags.apply_to(&mut file).unwrap();
        assert_eq!(file.trial.world.as_deref(), Some("hospital"));
        assert_eq!(file.trial.seed, Some(9));
        assert_eq!(file.localization.mode.as_deref(), Some("truth"));
        assert_eq!((file.dt.samples, file.dt.lambda), (Some(20), Some(0.5)));
    }

    #[test]
    fn a_value_no_trial_takes_is_refused_naming_the_flag_and_changes_nothing() {
        let cases = [
            (TrialOverrides { sim_time_cap_s: Some(0.0), ..Default::default() }, "--sim-time-cap-s"),
            (TrialOverrides { sim_time_cap_s: Some(f64::NAN), ..Default::default() }, "--sim-time-cap-s"),
            (TrialOverrides { samples: Some(0), ..Default::default() }, "--samples"),
            (TrialOverrides { lambda: Some(-0.1), ..Default::default() }, "--lambda"),
            (TrialOverrides { lambda: Some(f64::INFINITY), ..Default::default() }, "--lambda"),
        ];
        for (flags, flag) in cases {
            let mut file = TrialFile::from_toml("[trial]\nseed = 4\n").unwrap();
            let flags = TrialOverrides { seed: Some(7), ..flags };
            let error = flags.apply_to(&mut file).unwrap_err().to_string();
            assert!(error.starts_with(flag), "{error}");
            assert_eq!(file.trial.seed, Some(4), "nothing applied before the refusal");
        }
    }
}

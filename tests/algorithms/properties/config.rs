//! The trial configuration (`config/trial.toml`): any set of numeric keys with any values
//! resolves if and only if every value lies in its key's documented range, and a refusal names
//! a key that was given a value outside it, with that value.

use super::{runner, toml_float};
use explore::config::{ConfigError, TrialConfig, TrialFile};
use proptest::collection::btree_map;
use proptest::prelude::*;
use std::collections::BTreeMap;

/// A key's documented range (config/trial.toml's comments).
#[derive(Debug, Clone, Copy)]
enum Range {
    Positive,
    NonNegative,
    Finite,
    /// (0, 360]
    FieldOfView,
    /// [0, 0.5)
    FreeProbability,
    /// (0, 1]
    UnitInterval,
    /// An integer at least this.
    AtLeast(u64),
    /// An integer in 2..=100000.
    BeamCount,
}

const KEYS: &[(&str, Range)] = &[
    ("trial.dt_s", Range::Positive),
    ("trial.sim_time_cap_s", Range::Positive),
    ("laser.beam_count", Range::BeamCount),
    ("laser.fov_deg", Range::FieldOfView),
    ("laser.range_max_m", Range::Positive),
    ("laser.range_noise_sigma_m", Range::NonNegative),
    ("drive.footprint_radius_m", Range::Positive),
    ("drive.v_max_m_s", Range::Positive),
    ("drive.omega_max_rad_s", Range::Positive),
    ("drive.accel_max_m_s2", Range::Positive),
    ("drive.angular_accel_max_rad_s2", Range::Positive),
    ("drive.lookahead_m", Range::Positive),
    ("odometry.translation_sigma_frac", Range::NonNegative),
    ("odometry.translation_bias_frac", Range::Finite),
    ("odometry.rotation_sigma_rad_per_m", Range::NonNegative),
    ("odometry.rotation_sigma_frac", Range::NonNegative),
    ("odometry.rotation_bias_rad_per_m", Range::Finite),
    ("map.resolution_m", Range::Positive),
    ("map.margin_m", Range::NonNegative),
    ("explorer.p_free", Range::FreeProbability),
    ("explorer.d_max_m", Range::NonNegative),
    ("explorer.goal_tolerance_m", Range::Positive),
    ("explorer.goal_timeout_min_s", Range::Positive),
    ("explorer.goal_timeout_per_m_s", Range::NonNegative),
    ("explorer.max_stuck_attempts", Range::AtLeast(1)),
    ("dt.samples", Range::AtLeast(1)),
    ("dt.lambda", Range::NonNegative),
    ("dt.sample_radius_m", Range::Positive),
    ("slam.min_point_distance_m", Range::Positive),
    ("slam.max_iterations", Range::AtLeast(1)),
    ("slam.convergence_translation_m", Range::Positive),
    ("slam.convergence_rotation_deg", Range::Positive),
    ("slam.min_correspondences", Range::AtLeast(3)),
    ("slam.max_rmse_m", Range::Positive),
    ("slam.max_correction_m", Range::Positive),
    ("slam.max_correction_deg", Range::Positive),
    ("slam.degenerate_information", Range::NonNegative),
    ("slam.scan_sigma_m", Range::Positive),
    ("slam.pose_sigma_floor_m", Range::Positive),
    ("slam.pose_sigma_floor_deg", Range::Positive),
    ("slam.max_odometry_disagreement_chi2", Range::Positive),
    ("slam.heading_reference_weight", Range::NonNegative),
    ("slam.loop_check_every_m", Range::Positive),
    ("slam.loop_search_radius_m", Range::Positive),
    ("slam.loop_min_travel_m", Range::Positive),
    ("slam.loop_search_half_width_m", Range::Positive),
    ("slam.loop_search_half_angle_deg", Range::Positive),
    ("slam.loop_min_score", Range::UnitInterval),
    ("slam.loop_max_ambiguity", Range::UnitInterval),
];

/// A value as written: a float for float keys, an integer for integer keys.
#[derive(Debug, Clone, Copy)]
enum Value {
    Float(f64),
    Integer(u64),
}

impl Range {
    fn is_integer(self) -> bool {
        matches!(self, Range::AtLeast(_) | Range::BeamCount)
    }

    fn accepts(self, value: Value) -> bool {
        match (self, value) {
            (Range::Positive, Value::Float(v)) => v.is_finite() && v > 0.0,
            (Range::NonNegative, Value::Float(v)) => v.is_finite() && v >= 0.0,
            (Range::Finite, Value::Float(v)) => v.is_finite(),
            (Range::FieldOfView, Value::Float(v)) => v > 0.0 && v <= 360.0,
            (Range::FreeProbability, Value::Float(v)) => (0.0..0.5).contains(&v),
            (Range::UnitInterval, Value::Float(v)) => v > 0.0 && v <= 1.0,
            (Range::AtLeast(min), Value::Integer(n)) => n >= min,
            (Range::BeamCount, Value::Integer(n)) => (2..=100_000).contains(&n),
            _ => unreachable!("{self:?} given {value:?}"),
        }
    }
}

/// Floats on both sides of every range's edges, and the non-finite ones.
fn float() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => (1u32..2_000_000).prop_map(|k| f64::from(k) / 1000.0),
        2 => (1u32..1000).prop_map(|k| f64::from(k) / 1000.0),
        1 => (1u32..100_000).prop_map(|k| -f64::from(k) / 100.0),
        1 => prop::sample::select(vec![0.0, -0.0, 0.5, 1.0, 360.0, 360.5, 1e300, -1e300, 5e-324]),
        1 => prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
    ]
}

fn integer() -> impl Strategy<Value = u64> {
    prop_oneof![0u64..6, 0u64..200_000, Just(100_000), Just(100_001), Just(u32::MAX as u64)]
}

/// A set of keys (indices into [`KEYS`]) with values of their kind.
fn settings() -> impl Strategy<Value = BTreeMap<usize, Value>> {
    btree_map(0..KEYS.len(), (float(), integer()), 0..6).prop_map(|m| {
        m.into_iter()
            .map(|(i, (f, n))| (i, if KEYS[i].1.is_integer() { Value::Integer(n) } else { Value::Float(f) }))
            .collect()
    })
}

fn toml_text(settings: &BTreeMap<usize, Value>) -> String {
    let mut sections: BTreeMap<&str, Vec<String>> = BTreeMap::new();
    for (&i, &value) in settings {
        let (section, key) = KEYS[i].0.split_once('.').unwrap();
        let value = match value {
            Value::Float(v) => toml_float(v),
            Value::Integer(n) => n.to_string(),
        };
        sections.entry(section).or_default().push(format!("{key} = {value}"));
    }
    sections.iter().map(|(s, lines)| format!("[{s}]\n{}\n", lines.join("\n"))).collect()
}

proptest! {
    #![proptest_config(runner(512))]

    #[test]
    fn a_trial_file_resolves_iff_every_value_is_in_its_range(settings in settings()) {
        let text = toml_text(&settings);
        let file = TrialFile::from_toml(&text).unwrap_or_else(|e| panic!("{text}: {e}"));
        let refused: Vec<&str> =
            settings.iter().filter(|(i, v)| !KEYS[**i].1.accepts(**v)).map(|(i, _)| KEYS[*i].0).collect();
        match TrialConfig::resolve(&file) {
            Ok(_) => prop_assert!(refused.is_empty(), "{} resolved, but {:?} are out of range", text, refused),
            Err(ConfigError::Invalid { key, value, .. }) => {
                let i = KEYS.iter().position(|(k, _)| *k == key);
                prop_assert!(refused.contains(&key), "{}: refused {} = {}, not one of {:?}", text, key, value, refused);
                let written = match settings[&i.unwrap()] {
                    Value::Float(v) => v.to_string(),
                    Value::Integer(n) => n.to_string(),
                };
                prop_assert_eq!(value, written);
            }
            Err(other) => prop_assert!(false, "{}: {}", text, other),
        }
    }
}

#[test]
fn every_numeric_key_of_the_trial_file_is_covered() {
    // `correspondence_start_m`/`_end_m` are checked against each other and `trial.seed` takes
    // any integer; the rest are strings and booleans.
    let documented = include_str!("../../../config/trial.toml");
    let mut section = "";
    let mut checked = 0;
    for line in documented.lines().map(|l| l.split('#').next().unwrap_or_default().trim()) {
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = name;
        } else if let Some((key, value)) = line.split_once('=') {
            let (key, value) = (key.trim(), value.trim());
            let numeric = value.starts_with(|c: char| c.is_ascii_digit() || c == '-' || c == '.');
            let full = format!("{section}.{key}");
            if numeric
                && !key.contains(' ')
                && !full.starts_with("slam.correspondence_")
                && full != "trial.seed"
            {
                assert!(KEYS.iter().any(|(k, _)| *k == full), "{full} is not in KEYS");
                checked += 1;
            }
        }
    }
    assert_eq!(checked, KEYS.len(), "config/trial.toml documents keys KEYS does not have, or the reverse");
}

//! ROS map_server map descriptions (`map.yaml`): text → [`RawMapYaml`] → validated [`MapSpec`].
//!
//! The format is the one of ROS 1 `map_server`:
//!
//! ```yaml
//! image: map.png
//! resolution: 0.05            # metres per pixel (square pixels)
//! origin: [-10.0, -10.0, 0.0] # world pose of the lower-left corner of the image: x, y, yaw
//! negate: 0                   # 0/1 (true/false accepted too)
//! occupied_thresh: 0.65
//! free_thresh: 0.196
//! mode: trinary               # optional: trinary (default) or scale; raw is not supported
//! ```
//!
//! Unknown keys are rejected, so a typo does not silently fall back to a default.

use crate::geometry::Pose2;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Something wrong with a map YAML; every message starts with the file it is about.
#[derive(Debug, thiserror::Error)]
pub enum MapYamlError {
    /// The file could not be read.
    #[error("{file}: cannot read the map YAML: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// Not valid YAML, a missing or unknown key, or a value of the wrong type.
    #[error("{file}: {message}")]
    Syntax { file: String, message: String },
    /// A key is present but its value is not acceptable.
    #[error("{file}: {field} {problem}")]
    InvalidField { file: String, field: &'static str, problem: String },
}

/// `negate` as written: map_server files use `0`/`1`, some use `true`/`false`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum RawNegate {
    Bool(bool),
    Int(i64),
}

/// A map YAML exactly as written, before validation.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMapYaml {
    /// Image file name, relative to the YAML's directory unless absolute.
    pub image: String,
    /// Metres per pixel.
    pub resolution: f64,
    /// `[x_m, y_m, yaw_rad]` of the lower-left corner of the image.
    pub origin: Vec<f64>,
    pub negate: RawNegate,
    pub occupied_thresh: f64,
    pub free_thresh: f64,
    /// `trinary` (default), `scale` or `raw`.
    #[serde(default)]
    pub mode: Option<String>,
}

/// How map_server turns grey values into occupancy. Only free/not free matters for a world, and
/// both supported modes agree on it (`scale` only grades the values between the thresholds).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MapMode {
    #[default]
    Trinary,
    Scale,
}

/// A validated map description.
#[derive(Debug, Clone, PartialEq)]
pub struct MapSpec {
    /// The image, resolved against the YAML's directory when the YAML came from a file.
    pub image_path: PathBuf,
    /// Edge length of one (square) pixel in metres; finite and > 0.
    pub resolution_m: f64,
    /// World position of the lower-left corner of the image; `theta_rad` is always 0.
    pub origin: Pose2,
    /// If true, dark pixels are free (p = v / 255 instead of (255 − v) / 255).
    pub negate: bool,
    /// Occupancy probability above which a pixel is occupied; in [0, 1].
    pub occupied_thresh: f64,
    /// Occupancy probability below which a pixel is free; in [0, 1], < `occupied_thresh`.
    pub free_thresh: f64,
    pub mode: MapMode,
}

impl RawMapYaml {
    /// Parses YAML text; `file` names it in error messages.
    pub fn parse(text: &str, file: &str) -> Result<Self, MapYamlError> {
        serde_yaml_ng::from_str(text)
            .map_err(|e| MapYamlError::Syntax { file: file.to_string(), message: e.to_string() })
    }

    /// Validates the values. A relative `image` is joined to `base_dir` when given.
    pub fn resolve(&self, file: &str, base_dir: Option<&Path>) -> Result<MapSpec, MapYamlError> {
        let invalid = |field: &'static str, problem: String| MapYamlError::InvalidField {
            file: file.to_string(),
            field,
            problem,
        };
        let image = self.image.trim();
        if image.is_empty() {
            return Err(invalid("image", "must name an image file, got an empty string".into()));
        }
        if !(self.resolution.is_finite() && self.resolution > 0.0) {
            return Err(invalid("resolution", format!("must be a positive number, got {}", self.resolution)));
        }
        let [x_m, y_m, yaw_rad] = self.origin[..] else {
            return Err(invalid(
                "origin",
                format!("must be [x, y, yaw] (3 numbers), got {} numbers", self.origin.len()),
            ));
        };
        if !(x_m.is_finite() && y_m.is_finite()) {
            return Err(invalid("origin", format!("x and y must be finite, got [{x_m}, {y_m}]")));
        }
        if yaw_rad.is_nan() || yaw_rad.abs() > 1e-12 {
            return Err(invalid(
                "origin",
                format!("yaw must be 0 (rotated maps are not supported), got {yaw_rad}"),
            ));
        }
        let negate = match self.negate {
            RawNegate::Bool(b) => b,
            RawNegate::Int(0) => false,
            RawNegate::Int(1) => true,
            RawNegate::Int(other) => {
                return Err(invalid("negate", format!("must be 0 or 1 (or false/true), got {other}")));
            }
        };
        for (field, value) in [("occupied_thresh", self.occupied_thresh), ("free_thresh", self.free_thresh)] {
            if !(0.0..=1.0).contains(&value) {
                return Err(invalid(field, format!("must lie in [0, 1], got {value}")));
            }
        }
        if self.free_thresh >= self.occupied_thresh {
            return Err(invalid(
                "free_thresh",
                format!(
                    "must be less than occupied_thresh ({}), got {}",
                    self.occupied_thresh, self.free_thresh
                ),
            ));
        }
        let mode = match self.mode.as_deref().map(str::trim) {
            None | Some("trinary") => MapMode::Trinary,
            Some("scale") => MapMode::Scale,
            Some("raw") => {
                return Err(invalid("mode", "'raw' is not supported (use trinary or scale)".to_string()));
            }
            Some(other) => {
                return Err(invalid("mode", format!("must be trinary or scale, got '{other}'")));
            }
        };
        let image_path = match base_dir {
            Some(dir) if Path::new(image).is_relative() => dir.join(image),
            _ => PathBuf::from(image),
        };
        Ok(MapSpec {
            image_path,
            resolution_m: self.resolution,
            origin: Pose2::new(x_m, y_m, 0.0),
            negate,
            occupied_thresh: self.occupied_thresh,
            free_thresh: self.free_thresh,
            mode,
        })
    }
}

impl MapSpec {
    /// Parses and validates YAML text; `file` names it in error messages. The image path is kept
    /// as written (nothing to resolve it against).
    pub fn from_yaml_str(text: &str, file: &str) -> Result<Self, MapYamlError> {
        RawMapYaml::parse(text, file)?.resolve(file, None)
    }

    /// Reads, parses and validates a YAML file; a relative image path is resolved against the
    /// YAML's directory.
    pub fn load(yaml_path: &Path) -> Result<Self, MapYamlError> {
        let file = yaml_path.display().to_string();
        let text = std::fs::read_to_string(yaml_path)
            .map_err(|source| MapYamlError::Io { file: file.clone(), source })?;
        let dir = yaml_path.parent().unwrap_or_else(|| Path::new(""));
        RawMapYaml::parse(&text, &file)?.resolve(&file, Some(dir))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "# comment\nimage: m.png\nresolution: 0.05\norigin: [-1.0, 2.5, 0.0]\n\
                        negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

    fn with(line_from: &str, line_to: &str) -> String {
        GOOD.replace(line_from, line_to)
    }

    fn err(text: &str) -> String {
        MapSpec::from_yaml_str(text, "map.yaml").unwrap_err().to_string()
    }

    #[test]
    fn parses_a_good_file() {
        let s = MapSpec::from_yaml_str(GOOD, "map.yaml").unwrap();
        assert_eq!(s.image_path, PathBuf::from("m.png"));
        assert_eq!(s.resolution_m, 0.05);
        assert_eq!(s.origin, Pose2::new(-1.0, 2.5, 0.0));
        assert!(!s.negate);
        assert_eq!(s.mode, MapMode::Trinary);
        let s = MapSpec::from_yaml_str(&with("negate: 0", "negate: true"), "m").unwrap();
        assert!(s.negate);
        let s = MapSpec::from_yaml_str(&format!("{GOOD}mode: scale\n"), "m").unwrap();
        assert_eq!(s.mode, MapMode::Scale);
        let s = RawMapYaml::parse(GOOD, "m").unwrap().resolve("m", Some(Path::new("/a/b"))).unwrap();
        assert_eq!(s.image_path, PathBuf::from("/a/b/m.png"));
    }

    #[test]
    fn rejects_bad_values_naming_file_and_field() {
        let e = err(&with("resolution: 0.05", "resolution: -0.05"));
        assert_eq!(e, "map.yaml: resolution must be a positive number, got -0.05");
        assert!(err(&with("resolution: 0.05", "resolution: .nan")).contains("resolution"));
        assert!(err(&with("free_thresh: 0.196", "free_thresh: 0.7")).contains("free_thresh"));
        assert!(err(&with("free_thresh: 0.196", "free_thresh: -0.1")).contains("[0, 1]"));
        assert!(err(&with("occupied_thresh: 0.65", "occupied_thresh: 1.5")).contains("occupied"));
        assert!(err(&with("0.0]", "0.3]")).contains("yaw must be 0"));
        assert!(err(&with("[-1.0, 2.5, 0.0]", "[1.0, 2.0]")).contains("origin"));
        assert!(err(&with("negate: 0", "negate: 2")).contains("negate must be 0 or 1"));
        assert!(err(&with("image: m.png", "image: ''")).contains("image"));
        assert!(err(&format!("{GOOD}mode: raw\n")).contains("'raw' is not supported"));
        assert!(err(&format!("{GOOD}mode: fancy\n")).contains("mode"));
    }

    #[test]
    fn rejects_unknown_and_missing_keys_and_garbage() {
        let e = err(&format!("{GOOD}resolutoin: 0.1\n"));
        assert!(e.starts_with("map.yaml: ") && e.contains("resolutoin"), "{e}");
        let e = err(&GOOD.replace("image: m.png\n", ""));
        assert!(e.contains("image"), "{e}");
        assert!(err("[[[").starts_with("map.yaml: "));
        assert!(err("").starts_with("map.yaml: "));
    }

    #[test]
    fn missing_file_names_the_file() {
        let e = MapSpec::load(Path::new("/nonexistent/dir/map.yaml")).unwrap_err().to_string();
        assert!(e.starts_with("/nonexistent/dir/map.yaml: cannot read"), "{e}");
    }
}

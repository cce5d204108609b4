//! Building the map from scans: the ray model that turns a scan taken at a pose into hits and
//! misses of the reflection grid (Holz et al. 2010, sec. 2.1). Localization and every replica of
//! the map (the explorer's, a monitor's) run this same code on the same inputs, so their grids are
//! bit-identical without whole maps being sent.

mod scan_insertion;

pub use scan_insertion::{
    InsertionStats, MapReplica, apply_map_update, integrate_scan, invalid_readings, retract_scan,
};

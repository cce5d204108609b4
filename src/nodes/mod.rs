//! The robot's nodes. Each is a state plus a `step` from input messages to output messages; none
//! does I/O, reads a clock or depends on message arrival order, so a trial gives the same result
//! in every runtime.

mod drive;
mod explorer;
mod localization;
mod path_follower;
mod sensor;

pub use crate::geometry::LaserConfig;
pub use drive::{DriveConfig, DriveNode, DriveOutput, OdometryNoise};
pub use explorer::{
    BUMPED_AHEAD_M, BUMPED_EXPIRY_S, BUMPED_RADIUS_M, ExplorerConfig, ExplorerNode, ExplorerOutput,
    MAX_STUCK_ATTEMPTS_DEFAULT, STUCK_DISTANCE_M, STUCK_TIME_S, UNOBSERVABLE_RADIUS_DEFAULT_M,
    VIEWPOINT_ATTEMPTS_MAX,
};
pub use localization::{
    LocalizationConfig, LocalizationMode, LocalizationNode, LocalizationOutput, LocalizationStats, MapConfig,
    UnknownLocalization,
};
pub use path_follower::{PathFollower, PathFollowerConfig};
pub use sensor::SensorNode;

/// Random-stream ids: one ChaCha8 stream per trial seed and component (`set_stream`), so that adding
/// a draw in one component never shifts another's.
pub mod rng_stream {
    pub const SENSOR: u64 = 1;
    pub const DRIVE: u64 = 2;
    pub const LOCALIZATION: u64 = 3;
    pub const EXPLORER: u64 = 4;

    /// The generator of `stream` for the trial `seed`.
    pub fn rng(seed: u64, stream: u64) -> rand_chacha::ChaCha8Rng {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        rng
    }
}

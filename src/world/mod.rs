//! The simulated world: ground truth loaded from a ROS map_server YAML and its image.
//!
//! * [`map_yaml`]: the map description (`map.yaml`) → [`MapSpec`].
//! * [`image`]: PNG/PGM → [`GreyImage`].
//! * [`World`]: the free mask (only free pixels are free; unknown, occupied and outside the
//!   image are obstacles), with the laser's ray caster ([`World::cast_ray`]) and the footprint
//!   collider ([`FootprintCollider`]).
//! * [`catalog`]: the built-in worlds, `world.toml` files and `gen:KIND:SEED` specs.
//! * [`floorplan`]: seeded procedural floor plans (office, corridor, loop, aliasing, clutter, hall).

pub mod catalog;
mod clearance;
mod collision;
pub mod floorplan;
pub mod image;
pub mod map_yaml;
mod occupancy;
mod raycast;
mod rectangles;

pub use catalog::{
    START_AUTO, StartPose, StartToml, WorldSource, WorldSpec, WorldToml, builtin_world, builtin_world_names,
    generated_world, load_world_toml, resolve_world,
};
pub use clearance::{clearance_sq_cells, widest_free_pose};
pub use collision::{FootprintCollider, ObstacleGeometry, SWEEP_SAFETY_MARGIN_M};
pub use image::{GreyImage, ImageError, MAX_IMAGE_PIXELS, decode_image};
pub use map_yaml::{MapMode, MapSpec, MapYamlError, RawMapYaml, RawNegate};
pub use occupancy::{FreeRule, World, WorldError};
pub use raycast::ParryRaycaster;
pub use rectangles::{CellRect, obstacle_rectangles};

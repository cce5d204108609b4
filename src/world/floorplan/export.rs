//! Writing a world as a map_server map: `<name>.yaml` and a P5 `<name>.pgm`.

use super::FloorPlanError;
use crate::output::write_atomically;
use crate::world::World;
use std::path::{Path, PathBuf};

/// Grey values of written maps: map_saver's (see [`crate::output::map_pgm`]).
pub use crate::output::{PGM_FREE, PGM_OCCUPIED};

/// The P5 PGM of `world`'s free mask: top image row = the grid's last row.
pub fn world_pgm(world: &World) -> Vec<u8> {
    let free = world.free_mask();
    crate::output::grid_pgm(world.geometry(), |flat| if free.get(flat) { PGM_FREE } else { PGM_OCCUPIED })
}

/// The map_server YAML of `world` whose image is `image`.
pub fn world_yaml(world: &World, image: &str) -> String {
    crate::output::grid_yaml(world.geometry(), image)
}

/// Writes `dir/<name>.yaml` and `dir/<name>.pgm` (creating `dir`), each atomically (a temporary
/// file, then a rename; the image first, so a YAML never names a missing image). Returns the two
/// paths, YAML first.
pub fn write_map_server(world: &World, dir: &Path, name: &str) -> Result<(PathBuf, PathBuf), FloorPlanError> {
    let io = |e: crate::output::OutputError| FloorPlanError::Write(Box::new(e));
    std::fs::create_dir_all(dir)
        .map_err(|source| io(crate::output::OutputError::Io { path: dir.to_path_buf(), source }))?;
    let image = format!("{name}.pgm");
    let pgm = write_atomically(dir, &image, &world_pgm(world)).map_err(io)?;
    let yaml =
        write_atomically(dir, &format!("{name}.yaml"), world_yaml(world, &image).as_bytes()).map_err(io)?;
    Ok((yaml, pgm))
}

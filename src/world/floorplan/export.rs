//! Writing a world as a map_server map: `<name>.yaml` and a P5 `<name>.pgm`.

use super::FloorPlanError;
use crate::output::write_atomically;
use crate::world::World;
use std::path::{Path, PathBuf};

/// Grey value of a free pixel in written maps (occupancy (255 − 254) / 255 < `free_thresh`).
pub const PGM_FREE: u8 = 254;
/// Grey value of an occupied pixel in written maps.
pub const PGM_OCCUPIED: u8 = 0;

/// The P5 PGM of `world`'s free mask: top image row = the grid's last row.
pub fn world_pgm(world: &World) -> Vec<u8> {
    let g = world.geometry();
    let (w, h) = (g.width as usize, g.height as usize);
    let mut out = format!("P5\n{w} {h}\n255\n").into_bytes();
    out.reserve(w * h);
    for row in world.free_mask().chunks_exact(w).rev() {
        out.extend(row.iter().map(|&f| if f { PGM_FREE } else { PGM_OCCUPIED }));
    }
    debug_assert_eq!(out.len() - format!("P5\n{w} {h}\n255\n").len(), w * h);
    out
}

/// The map_server YAML of `world` whose image is `image`.
pub fn world_yaml(world: &World, image: &str) -> String {
    let g = world.geometry();
    format!(
        "image: {image}\nresolution: {:?}\norigin: [{:?}, {:?}, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        g.resolution_m, g.origin.x_m, g.origin.y_m
    )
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

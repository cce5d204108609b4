//! The final map as a ROS map_server map: `map.yaml` and a P5 `map.pgm` with the grey values
//! `map_saver` writes (ROS 1 `map_server/src/map_saver.cpp`): occupied 0, free 254, unknown 205.
//! Loaded with map_server's trinary rule and the thresholds below, 254 reads as free and 205 and
//! 0 as not free, so the file gives back exactly the map's free cells.

use crate::grid::{GridGeometry, ReflectionGrid};

/// Grey value of an observed obstacle (map_saver's occupied).
pub const PGM_OCCUPIED: u8 = 0;
/// Grey value of an observed free cell (map_saver's free).
pub const PGM_FREE: u8 = 254;
/// Grey value of an unknown cell (map_saver's unknown: p = 50/255 ≈ 0.196, the free threshold).
pub const PGM_UNKNOWN: u8 = 205;
/// `occupied_thresh` that map_saver writes.
pub const YAML_OCCUPIED_THRESH: f64 = 0.65;
/// `free_thresh` that map_saver writes.
pub const YAML_FREE_THRESH: f64 = 0.196;

/// The map's cells as a P5 PGM, top row first: unknown cells [`PGM_UNKNOWN`], observed cells with
/// a reflection probability above `p_free` (the explorer's obstacles) [`PGM_OCCUPIED`], other
/// observed cells [`PGM_FREE`].
pub fn map_pgm(map: &ReflectionGrid, p_free: f32) -> Vec<u8> {
    let counts = map.counts();
    grid_pgm(map.geometry(), |flat| {
        let c = counts.at(flat);
        if c.is_unknown() {
            PGM_UNKNOWN
        } else if c.probability() > p_free {
            PGM_OCCUPIED
        } else {
            PGM_FREE
        }
    })
}

/// A P5 PGM of the cells of `geometry`, top image row = the grid's last row, each cell's grey
/// given by `grey(flat index)`.
pub fn grid_pgm(geometry: &GridGeometry, grey: impl Fn(usize) -> u8) -> Vec<u8> {
    let (w, h) = (geometry.width as usize, geometry.height as usize);
    let mut out = format!("P5\n{w} {h}\n255\n").into_bytes();
    out.reserve(w * h);
    for y in (0..h).rev() {
        out.extend((y * w..(y + 1) * w).map(&grey));
    }
    out
}

/// The map_server description of `image` holding `map` (as [`map_pgm`] writes it).
pub fn map_yaml(map: &ReflectionGrid, image: &str) -> String {
    grid_yaml(map.geometry(), image)
}

/// The map_server description of `image`, a [`grid_pgm`] of `geometry`.
pub fn grid_yaml(geometry: &GridGeometry, image: &str) -> String {
    let g = geometry;
    // `{:?}` prints the shortest text that reads back as the same f64 (and always a decimal point).
    format!(
        "image: {image}\nresolution: {:?}\norigin: [{:?}, {:?}, 0.0]\nnegate: 0\noccupied_thresh: {YAML_OCCUPIED_THRESH}\nfree_thresh: {YAML_FREE_THRESH}\n",
        g.resolution_m, g.origin.x_m, g.origin.y_m
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::WorldPoint;
    use crate::grid::{CellCounts, GridGeometry};
    use crate::world::{FreeRule, MapSpec, World, decode_image};

    fn sample_map() -> ReflectionGrid {
        let g = GridGeometry::new(WorldPoint::new(-1.25, 0.3), 0.05, 7, 4);
        let mut map = ReflectionGrid::new(g);
        for i in 0..g.len() {
            match i % 3 {
                0 => {}
                1 => {
                    map.set(i, CellCounts { hits: 0, misses: 3 });
                }
                _ => {
                    map.set(i, CellCounts { hits: 2, misses: 1 });
                }
            }
        }
        map.set(5, CellCounts { hits: 1, misses: 3 }); // p = 0.25 = p_free: free
        map
    }

    #[test]
    fn pgm_has_map_saver_values_top_row_first() {
        let map = sample_map();
        let pgm = map_pgm(&map, 0.25);
        let img = decode_image(&pgm).unwrap();
        assert_eq!((img.width, img.height), (7, 4));
        // Grid cell (x, y) is image pixel (x, height - 1 - y).
        assert_eq!(img.get(0, 3), Some(PGM_UNKNOWN)); // flat 0
        assert_eq!(img.get(1, 3), Some(PGM_FREE)); // flat 1
        assert_eq!(img.get(2, 3), Some(PGM_OCCUPIED)); // flat 2
        assert_eq!(img.get(5, 3), Some(PGM_FREE)); // flat 5, p = p_free
        assert_eq!(img.get(0, 2), Some(PGM_FREE)); // flat 7
    }

    #[test]
    fn yaml_and_pgm_load_back_with_the_maps_free_cells() {
        let map = sample_map();
        let dir = std::env::temp_dir().join(format!("explore-map-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("map.pgm"), map_pgm(&map, 0.25)).unwrap();
        std::fs::write(dir.join("map.yaml"), map_yaml(&map, "map.pgm")).unwrap();
        let spec = MapSpec::load(&dir.join("map.yaml")).unwrap();
        assert_eq!(spec.resolution_m, 0.05);
        assert_eq!(spec.origin.position(), WorldPoint::new(-1.25, 0.3));
        assert_eq!((spec.occupied_thresh, spec.free_thresh), (0.65, 0.196));
        let world = World::load(&dir.join("map.yaml"), FreeRule::MapServer).unwrap();
        assert_eq!(world.geometry(), map.geometry());
        for i in 0..map.geometry().len() {
            let free = !map.is_unknown(i) && map.probability(i) <= 0.25;
            assert_eq!(world.is_free_flat(i), free, "cell {i}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

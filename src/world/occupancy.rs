//! [`World`]: the simulated ground truth, a free/obstacle mask over the map image's pixels.

use super::image::{GreyImage, ImageError, decode_image};
use super::map_yaml::{MapSpec, MapYamlError};
use crate::geometry::WorldPoint;
use crate::grid::{CellBits, CellIndex, GridGeometry};
use std::path::{Path, PathBuf};

/// How grey values become free space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FreeRule {
    /// ROS map_server trinary: p = (255 − v) / 255 (or v / 255 with `negate`); free iff
    /// p < `free_thresh`. Occupied (p > `occupied_thresh`) and unknown pixels are obstacles.
    #[default]
    MapServer,
    /// Free iff grey ≥ the threshold, everything else an obstacle (the ipa room-segmentation
    /// benchmark reads its maps with `GreyAtLeast(250)`). The YAML thresholds are ignored.
    GreyAtLeast(u8),
}

impl FreeRule {
    /// Whether a pixel of grey value `v` is free under this rule and `spec`'s thresholds.
    pub fn is_free(self, v: u8, spec: &MapSpec) -> bool {
        match self {
            FreeRule::MapServer => {
                let p = if spec.negate { f64::from(v) / 255.0 } else { (255.0 - f64::from(v)) / 255.0 };
                p < spec.free_thresh
            }
            FreeRule::GreyAtLeast(t) => v >= t,
        }
    }
}

/// Why a world could not be built or loaded.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error(transparent)]
    MapYaml(#[from] MapYamlError),
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{image}: {source}")]
    Image {
        image: String,
        #[source]
        source: ImageError,
    },
    #[error("{image}: {problem}")]
    BadImage { image: String, problem: String },
    #[error("{file}: {problem}")]
    WorldToml { file: String, problem: String },
    #[error(
        "unknown world '{0}' (built-in: {names}; gen:KIND:SEED with KIND one of {kinds}; or a path \
         to a map_server .yaml or a world.toml)",
        names = super::catalog::builtin_world_names().join(", "),
        kinds = super::floorplan::FloorPlanKind::names()
    )]
    UnknownWorld(String),
    #[error(transparent)]
    FloorPlan(#[from] super::floorplan::FloorPlanError),
}

/// The simulated ground truth: which cells of the map image are free. Only free pixels are
/// free; occupied and unknown pixels are obstacles, and so is everything outside the image.
///
/// Cells are the image pixels, in grid order (row 0 = bottom image row).
#[derive(Debug, Clone)]
pub struct World {
    name: String,
    geometry: GridGeometry,
    /// Grid order, `geometry.len()` cells, one bit each (a `bool` per cell cost 4.7 MB on the
    /// 4.7 million cells of `ipa_office_g`; the bits 0.6 MB).
    free: CellBits,
    /// For the ray caster: per cell, the chessboard distance in cells to the nearest obstacle
    /// (0 = obstacle, capped at 255), with a one-cell obstacle border, `(width + 2) × (height + 2)`
    /// (the border stops every ray, so the caster needs no bounds checks).
    ray_map: Vec<u8>,
    free_count: usize,
}

impl World {
    /// Builds a world from a validated map description and its decoded image.
    pub fn from_map_spec(
        name: &str,
        spec: &MapSpec,
        image: &GreyImage,
        rule: FreeRule,
    ) -> Result<World, WorldError> {
        let label = spec.image_path.display().to_string();
        let (w, h) = (image.width as usize, image.height as usize);
        if w == 0 || h == 0 || image.pixels.len() != w * h {
            return Err(WorldError::BadImage {
                image: label,
                problem: format!(
                    "{} pixels for a {} x {} image",
                    image.pixels.len(),
                    image.width,
                    image.height
                ),
            });
        }
        let mut free = vec![false; w * h];
        for (y, grid_row) in free.chunks_exact_mut(w).enumerate() {
            let image_row = &image.pixels[(h - 1 - y) * w..(h - y) * w];
            for (cell, &v) in grid_row.iter_mut().zip(image_row) {
                *cell = rule.is_free(v, spec);
            }
        }
        let geometry =
            GridGeometry::new(spec.origin.position(), spec.resolution_m, image.width, image.height);
        Self::from_free_mask(name, geometry, free)
    }

    /// Builds a world from a free mask in grid order (`geometry.len()` entries). Fails if the
    /// mask does not match the geometry or the geometry is empty, not finite or too large.
    pub fn from_free_mask(name: &str, geometry: GridGeometry, free: Vec<bool>) -> Result<World, WorldError> {
        let bad = |problem: String| WorldError::BadImage { image: name.to_string(), problem };
        if free.len() != geometry.len() || geometry.is_empty() {
            return Err(bad(format!(
                "free mask has {} entries for a {} x {} grid",
                free.len(),
                geometry.width,
                geometry.height
            )));
        }
        let res = geometry.resolution_m;
        if !(res.is_finite() && res > 0.0 && geometry.origin.is_finite()) {
            return Err(bad(format!(
                "grid origin ({}, {}) and resolution {} must be finite, resolution > 0",
                geometry.origin.x_m, geometry.origin.y_m, geometry.resolution_m
            )));
        }
        if geometry.width >= i32::MAX as u32 - 2 || geometry.height >= i32::MAX as u32 - 2 {
            return Err(bad("grid too large".into()));
        }
        let (w, h) = (geometry.width as usize, geometry.height as usize);
        let ray_map = super::raycast::padded_chessboard_distance(&free, w, h);
        let free_count = free.iter().filter(|&&f| f).count();
        let free = CellBits::from_bools(&free);
        Ok(World { name: name.to_string(), geometry, free, ray_map, free_count })
    }

    /// Reads a map_server YAML and its image (relative to the YAML's directory).
    /// The world is named after the YAML's file stem.
    pub fn load(yaml_path: &Path, rule: FreeRule) -> Result<World, WorldError> {
        let spec = MapSpec::load(yaml_path)?;
        let bytes = std::fs::read(&spec.image_path)
            .map_err(|source| WorldError::Io { path: spec.image_path.clone(), source })?;
        let image = decode_image(&bytes)
            .map_err(|source| WorldError::Image { image: spec.image_path.display().to_string(), source })?;
        let name = yaml_path.file_stem().map(|s| s.to_string_lossy()).unwrap_or_default();
        World::from_map_spec(&name, &spec, &image, rule)
    }

    /// Builds a world from YAML text and image bytes held in memory (e.g. embedded in the
    /// binary); the YAML's `image` entry is not opened.
    pub fn from_bytes(
        name: &str,
        yaml_text: &str,
        image_bytes: &[u8],
        rule: FreeRule,
    ) -> Result<World, WorldError> {
        let spec = MapSpec::from_yaml_str(yaml_text, &format!("{name}: map yaml"))?;
        let image = decode_image(image_bytes).map_err(|source| WorldError::Image {
            image: format!("{name}: {}", spec.image_path.display()),
            source,
        })?;
        World::from_map_spec(name, &spec, &image, rule)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Renames the world (e.g. after the `name` of its `world.toml`).
    pub fn set_name(&mut self, name: &str) {
        self.name = name.to_string();
    }

    /// The grid of the world's cells (one per image pixel).
    pub fn geometry(&self) -> &GridGeometry {
        &self.geometry
    }

    /// Whether `cell` is free; false outside the image.
    pub fn is_free(&self, cell: CellIndex) -> bool {
        self.geometry.flat_index(cell).is_some_and(|i| self.free.get(i))
    }

    /// Whether the cell with flat index `flat` is free; false past the end.
    pub fn is_free_flat(&self, flat: usize) -> bool {
        self.free.get(flat)
    }

    /// Whether the cell containing `point` is free; false outside the image or for NaN.
    pub fn is_free_point(&self, point: WorldPoint) -> bool {
        point.is_finite() && self.is_free(self.geometry.cell_of(point))
    }

    /// The free mask in grid order (flat index `y · width + x`), one bit per cell.
    pub fn free_mask(&self) -> &CellBits {
        &self.free
    }

    pub fn free_cell_count(&self) -> usize {
        self.free_count
    }

    /// Free area in square metres.
    pub fn free_area_m2(&self) -> f64 {
        self.free_count as f64 * self.geometry.resolution_m * self.geometry.resolution_m
    }

    /// The ray caster's padded distance map (see the field).
    pub(super) fn ray_map(&self) -> &[u8] {
        &self.ray_map
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const YAML: &str = "image: t.pgm\nresolution: 0.5\norigin: [1.0, -2.0, 0.0]\nnegate: 0\n\
                        occupied_thresh: 0.65\nfree_thresh: 0.196\n";

    #[test]
    fn rows_are_flipped_and_top_left_black_is_top_row() {
        // 3 x 2 image, top row: black, white, white; bottom row: white, grey 150, white.
        let pgm = b"P5 3 2 255\n\x00\xff\xff\xff\x96\xff";
        let w = World::from_bytes("t", YAML, pgm, FreeRule::MapServer).unwrap();
        let g = w.geometry();
        assert_eq!((g.width, g.height), (3, 2));
        assert!(!w.is_free(CellIndex::new(0, 1)), "top-left pixel is at (0, height-1)");
        assert!(w.is_free(CellIndex::new(0, 0)));
        assert!(!w.is_free(CellIndex::new(1, 0)), "unknown grey is an obstacle");
        assert!(w.is_free(CellIndex::new(1, 1)));
        assert!(!w.is_free(CellIndex::new(-1, 0)) && !w.is_free(CellIndex::new(3, 0)));
        assert_eq!(w.free_cell_count(), 4);
        assert_eq!(w.free_mask().to_bools(), [true, false, true, false, true, true]);
        assert!(w.is_free_point(WorldPoint::new(1.1, -1.9)));
        assert!(!w.is_free_point(WorldPoint::new(1.1, -1.1)));
        assert!(!w.is_free_point(WorldPoint::new(0.9, -1.9)));
        assert!(!w.is_free_point(WorldPoint::new(f64::NAN, 0.0)));
        assert!(w.is_free_flat(5) && !w.is_free_flat(6));
        assert_eq!(w.free_area_m2(), 1.0);
        // Under the ipa rule, grey 150 is an obstacle as well, and 255 is free.
        let w = World::from_bytes("t", YAML, pgm, FreeRule::GreyAtLeast(150)).unwrap();
        assert!(w.is_free(CellIndex::new(1, 0)));
        let neg = YAML.replace("negate: 0", "negate: 1");
        let w = World::from_bytes("t", &neg, pgm, FreeRule::MapServer).unwrap();
        assert_eq!(w.free_cell_count(), 1);
    }

    /// The free bits hold what a `bool` per cell held: on a 67 × 3 image (odd width, rows that
    /// straddle 64-bit words), every cell, every flat index past the end, and the count.
    #[test]
    fn free_bits_match_the_bool_mask_on_an_odd_width_image() {
        let (w, h) = (67usize, 3usize);
        let grey = |i: usize| if (i * 7 + i / 5).is_multiple_of(3) { 0u8 } else { 255 };
        let mut pgm = format!("P5 {w} {h} 255\n").into_bytes();
        pgm.extend((0..w * h).map(grey));
        let world = World::from_bytes("t", YAML, &pgm, FreeRule::MapServer).unwrap();
        // The old mask: grid row y is image row h - 1 - y.
        let bools: Vec<bool> = (0..w * h).map(|i| grey((h - 1 - i / w) * w + i % w) == 255).collect();
        assert_eq!(world.free_mask().to_bools(), bools);
        assert_eq!(world.free_mask().len(), w * h);
        assert_eq!(world.free_cell_count(), bools.iter().filter(|&&f| f).count());
        for (i, &free) in bools.iter().enumerate() {
            assert_eq!(world.is_free_flat(i), free, "{i}");
            assert_eq!(world.is_free(CellIndex::new((i % w) as i32, (i / w) as i32)), free, "{i}");
        }
        assert!((w * h..w * h + 70).all(|i| !world.is_free_flat(i)), "past the end: not free");
        let same = World::from_free_mask("t", *world.geometry(), bools).unwrap();
        assert_eq!(same.free_mask(), world.free_mask());
    }

    #[test]
    fn bad_inputs_are_errors() {
        let e = World::from_bytes("t", YAML, b"P5 3 2 255\n\x00", FreeRule::MapServer);
        assert!(e.unwrap_err().to_string().contains("truncated"));
        let e = World::from_bytes("t", "resolution: 1", b"", FreeRule::MapServer);
        assert!(matches!(e, Err(WorldError::MapYaml(_))));
        let spec = MapSpec::from_yaml_str(YAML, "y").unwrap();
        let img = GreyImage { width: 2, height: 2, pixels: vec![0; 3] };
        assert!(World::from_map_spec("t", &spec, &img, FreeRule::MapServer).is_err());
        let e = World::load(Path::new("/nonexistent/map.yaml"), FreeRule::MapServer);
        assert!(e.unwrap_err().to_string().contains("/nonexistent/map.yaml"));
    }
}

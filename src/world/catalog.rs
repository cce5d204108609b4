//! Named worlds: the built-in ones (embedded in the binary from `config/worlds/`), generated
//! floor plans (`gen:KIND:SEED`, see [`super::floorplan`]), and worlds described by a
//! `world.toml` or a bare map_server YAML on disk.
//!
//! A `world.toml`:
//!
//! ```toml
//! name = "cave"
//! map = "stage_cave.yaml"          # relative to the world.toml's directory
//! start = { x_m = 2.0, y_m = 2.0, theta_deg = 45.0 }
//! description = "..."              # optional
//! paper = "Table 1"                # optional: what of Holz et al. (2010) it corresponds to
//! ```

use super::floorplan::{FloorPlanKind, generate, parse_gen_spec};
use super::occupancy::{FreeRule, World, WorldError};
use crate::geometry::{Pose2, normalize_angle_rad};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

macro_rules! world_file {
    ($dir:literal, $file:literal) => {
        concat!(env!("CARGO_MANIFEST_DIR"), "/config/worlds/", $dir, "/", $file)
    };
}

/// A world whose files are compiled into the binary.
struct Builtin {
    name: &'static str,
    world_toml: &'static str,
    yaml: &'static str,
    image: &'static [u8],
}

const BUILTINS: [Builtin; 3] = [
    Builtin {
        name: "cave",
        world_toml: include_str!(world_file!("cave", "world.toml")),
        yaml: include_str!(world_file!("cave", "stage_cave.yaml")),
        image: include_bytes!(world_file!("cave", "stage_cave.png")),
    },
    Builtin {
        name: "hospital",
        world_toml: include_str!(world_file!("hospital", "world.toml")),
        yaml: include_str!(world_file!("hospital", "stage_hospital_section_40x18m.yaml")),
        image: include_bytes!(world_file!("hospital", "stage_hospital_section_40x18m.png")),
    },
    Builtin {
        name: "avz",
        world_toml: include_str!(world_file!("avz", "world.toml")),
        yaml: include_str!(world_file!("avz", "uos_avz5floor_open.yaml")),
        image: include_bytes!(world_file!("avz", "uos_avz5floor_open.png")),
    },
];

/// Names of the built-in worlds, in catalogue order.
pub fn builtin_world_names() -> &'static [&'static str] {
    &["cave", "hospital", "avz"]
}

/// Where a [`WorldSpec`] came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WorldSource {
    /// Embedded in the binary (from `config/worlds/<name>/`).
    Builtin,
    /// A `world.toml` on disk.
    WorldToml(PathBuf),
    /// A bare map_server YAML on disk (no start pose).
    MapYaml(PathBuf),
    /// A generated floor plan (`gen:KIND:SEED`).
    Generated { kind: FloorPlanKind, seed: u64 },
}

/// A start pose other than the world's own: `--start auto` or `--start x,y,theta`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartPose {
    /// The free cell farthest from any obstacle (ties: lowest flat index), heading 0
    /// ([`super::widest_free_pose`]).
    Auto,
    /// This pose in the world frame.
    At(Pose2),
}

/// The keyword of [`StartPose::Auto`] in flags and configuration files.
pub const START_AUTO: &str = "auto";

/// A world together with what its description says about it.
#[derive(Debug, Clone)]
pub struct WorldSpec {
    pub name: String,
    pub world: World,
    /// The start pose; `Some` for built-in worlds and `world.toml`s, `None` for a bare YAML (the
    /// caller supplies one).
    pub start: Option<Pose2>,
    pub description: String,
    /// Which part of Holz et al. (2010) the world corresponds to (empty if none).
    pub paper: String,
    pub source: WorldSource,
}

impl WorldSpec {
    /// The start pose of a trial in this world: `choice` if given (`Auto`: the widest free cell),
    /// else the world's own, else (a bare YAML) the widest free cell. `None` only if the world has
    /// no free cell.
    pub fn start_pose(&self, choice: Option<StartPose>) -> Option<Pose2> {
        match choice {
            Some(StartPose::At(p)) => Some(p),
            Some(StartPose::Auto) => super::widest_free_pose(&self.world),
            None => self.start.or_else(|| super::widest_free_pose(&self.world)),
        }
    }
}

/// `start = { x_m, y_m, theta_deg }` in a `world.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartToml {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_deg: f64,
}

/// The contents of a `world.toml`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldToml {
    pub name: String,
    /// The map_server YAML, relative to the `world.toml`'s directory.
    pub map: String,
    pub start: StartToml,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub paper: String,
}

impl WorldToml {
    /// Parses a `world.toml`; `file` names it in error messages.
    pub fn parse(text: &str, file: &str) -> Result<Self, WorldError> {
        let bad = |problem: String| WorldError::WorldToml { file: file.to_string(), problem };
        let t: WorldToml = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        if t.name.trim().is_empty() {
            return Err(bad("name must not be empty".into()));
        }
        if t.map.trim().is_empty() {
            return Err(bad("map must name a map_server .yaml".into()));
        }
        let s = t.start;
        if !(s.x_m.is_finite() && s.y_m.is_finite() && s.theta_deg.is_finite()) {
            return Err(bad(format!(
                "start must be finite, got x_m = {}, y_m = {}, theta_deg = {}",
                s.x_m, s.y_m, s.theta_deg
            )));
        }
        Ok(t)
    }

    /// The start pose, heading in radians wrapped to (−π, π].
    pub fn start_pose(&self) -> Pose2 {
        let s = self.start;
        Pose2::new(s.x_m, s.y_m, normalize_angle_rad(s.theta_deg.to_radians()))
    }

    fn into_spec(self, world: World, file: &str, source: WorldSource) -> Result<WorldSpec, WorldError> {
        let start = self.start_pose();
        if !world.is_free_point(start.position()) {
            return Err(WorldError::WorldToml {
                file: file.to_string(),
                problem: format!(
                    "start ({}, {}) is not in the free space of map {}",
                    start.x_m, start.y_m, self.map
                ),
            });
        }
        Ok(WorldSpec {
            name: self.name,
            world,
            start: Some(start),
            description: self.description,
            paper: self.paper,
            source,
        })
    }
}

/// Loads the built-in world `name` (see [`builtin_world_names`]), or `None` if there is none.
pub fn builtin_world(name: &str, rule: FreeRule) -> Option<Result<WorldSpec, WorldError>> {
    let b = BUILTINS.iter().find(|b| b.name == name)?;
    let file = format!("built-in world '{}': world.toml", b.name);
    Some(WorldToml::parse(b.world_toml, &file).and_then(|t| {
        let world = World::from_bytes(b.name, b.yaml, b.image, rule)?;
        t.into_spec(world, &file, WorldSource::Builtin)
    }))
}

/// Reads a `world.toml` and the map it names (relative to the file's directory).
pub fn load_world_toml(path: &Path, rule: FreeRule) -> Result<WorldSpec, WorldError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|source| WorldError::Io { path: path.to_path_buf(), source })?;
    let t = WorldToml::parse(&text, &file)?;
    let dir = path.parent().unwrap_or_else(|| Path::new(""));
    let mut world = World::load(&dir.join(&t.map), rule)?;
    world.set_name(&t.name);
    t.into_spec(world, &file, WorldSource::WorldToml(path.to_path_buf()))
}

/// The generated world of `kind` and `seed` (see [`super::floorplan`]), named `gen-KIND-SEED`.
pub fn generated_world(kind: FloorPlanKind, seed: u64) -> Result<WorldSpec, WorldError> {
    let plan = generate(kind, seed)?;
    Ok(WorldSpec {
        name: plan.name,
        world: plan.world,
        start: Some(plan.start),
        description: format!("generated {kind} floor plan, seed {seed}, {} rooms", plan.room_count),
        paper: String::new(),
        source: WorldSource::Generated { kind, seed },
    })
}

/// Resolves a `--world` argument: a built-in name, `gen:KIND:SEED` (a generated floor plan), a
/// path to a map_server `.yaml`/`.yml` (no start pose), or a path to a `world.toml` (any `.toml`
/// file).
pub fn resolve_world(arg: &str, rule: FreeRule) -> Result<WorldSpec, WorldError> {
    if let Some(spec) = builtin_world(arg, rule) {
        return spec;
    }
    if let Some(parsed) = parse_gen_spec(arg) {
        let (kind, seed) = parsed?;
        return generated_world(kind, seed);
    }
    let path = Path::new(arg);
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("yaml" | "yml") => {
            let world = World::load(path, rule)?;
            Ok(WorldSpec {
                name: world.name().to_string(),
                world,
                start: None,
                description: String::new(),
                paper: String::new(),
                source: WorldSource::MapYaml(path.to_path_buf()),
            })
        }
        Some("toml") => load_world_toml(path, rule),
        _ => Err(WorldError::UnknownWorld(arg.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::WorldPoint;
    use crate::grid::CellIndex;

    fn config_path(rel: &str) -> String {
        format!("{}/config/worlds/{rel}", env!("CARGO_MANIFEST_DIR"))
    }

    /// Brute force: the distance from `p` to the nearest obstacle cell square (outside included).
    fn brute_clearance_m(world: &World, p: WorldPoint, search_m: f64) -> f64 {
        let g = world.geometry();
        let lo = g.cell_of(WorldPoint::new(p.x_m - search_m, p.y_m - search_m));
        let hi = g.cell_of(WorldPoint::new(p.x_m + search_m, p.y_m + search_m));
        let mut best = search_m;
        for y in lo.y..=hi.y {
            for x in lo.x..=hi.x {
                if world.is_free(CellIndex::new(x, y)) {
                    continue;
                }
                let x0 = g.origin.x_m + f64::from(x) * g.resolution_m;
                let y0 = g.origin.y_m + f64::from(y) * g.resolution_m;
                let dx = (x0 - p.x_m).max(p.x_m - x0 - g.resolution_m).max(0.0);
                let dy = (y0 - p.y_m).max(p.y_m - y0 - g.resolution_m).max(0.0);
                best = best.min(dx.hypot(dy));
            }
        }
        best
    }

    /// Free area (m²) 4-connected to the cell of `p`.
    fn connected_area_m2(world: &World, p: WorldPoint) -> f64 {
        let g = world.geometry();
        let (w, h) = (g.width as usize, g.height as usize);
        let Some(start) = g.flat_index(g.cell_of(p)) else {
            return 0.0;
        };
        let mut seen = vec![false; w * h];
        let mut stack = vec![start];
        seen[start] = true;
        let mut n = 0usize;
        while let Some(i) = stack.pop() {
            n += 1;
            let (x, y) = (i % w, i / w);
            let mut visit = |j: usize| {
                if world.is_free_flat(j) && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1)
            }
            if x + 1 < w {
                visit(i + 1)
            }
            if y > 0 {
                visit(i - w)
            }
            if y + 1 < h {
                visit(i + w)
            }
        }
        n as f64 * g.resolution_m * g.resolution_m
    }

    #[test]
    fn builtin_worlds_load_with_free_starts_and_plausible_areas() {
        // (name, free area range m², area connected to the start at least m²)
        let expect =
            [("cave", 245.0, 256.0, 190.0), ("hospital", 650.0, 720.0, 480.0), ("avz", 300.0, 380.0, 320.0)];
        assert_eq!(builtin_world_names().len(), expect.len());
        for (name, lo, hi, connected) in expect {
            let spec = resolve_world(name, FreeRule::MapServer).unwrap();
            assert_eq!(spec.name, name);
            assert_eq!(spec.world.name(), name);
            assert_eq!(spec.source, WorldSource::Builtin);
            assert!(!spec.description.is_empty() && spec.paper.contains("Table"));
            let area = spec.world.free_area_m2();
            assert!((lo..=hi).contains(&area), "{name}: free area {area} m²");
            let start = spec.start.unwrap();
            let p = start.position();
            assert!(spec.world.is_free_point(p), "{name}");
            let collider = spec.world.collider();
            let c = collider.clearance_m(p);
            assert!(c >= 0.5, "{name}: clearance {c}");
            assert!(!collider.footprint_collides(p, 0.5), "{name}");
            let b = brute_clearance_m(&spec.world, p, 2.0);
            assert!(b >= 0.5 && (b - c).abs() < 1e-3, "{name}: brute {b} vs parry {c}");
            let reach = connected_area_m2(&spec.world, p);
            assert!(reach >= connected, "{name}: {reach} m² connected to the start");
        }
    }

    #[test]
    fn stage_bitmaps_agree_under_map_server_and_stage_rules() {
        for name in ["cave", "hospital"] {
            let a = resolve_world(name, FreeRule::MapServer).unwrap().world;
            let b = resolve_world(name, FreeRule::GreyAtLeast(128)).unwrap().world;
            assert_eq!(a.free_mask(), b.free_mask(), "{name}");
        }
    }

    #[test]
    fn resolve_paths_and_errors() {
        let yaml = config_path("cave/stage_cave.yaml");
        let spec = resolve_world(&yaml, FreeRule::MapServer).unwrap();
        assert_eq!(spec.start, None);
        assert_eq!(spec.name, "stage_cave");
        assert_eq!(spec.source, WorldSource::MapYaml(PathBuf::from(&yaml)));
        let builtin = resolve_world("cave", FreeRule::MapServer).unwrap();
        assert_eq!(spec.world.free_mask(), builtin.world.free_mask());

        let toml_path = config_path("avz/world.toml");
        let spec = resolve_world(&toml_path, FreeRule::MapServer).unwrap();
        assert_eq!(spec.name, "avz");
        assert_eq!(spec.start, resolve_world("avz", FreeRule::MapServer).unwrap().start);
        assert!(matches!(spec.source, WorldSource::WorldToml(_)));
        let theta = spec.start.unwrap().theta_rad;
        assert!((theta - std::f64::consts::PI).abs() < 1e-12, "{theta}");

        let e = resolve_world("kitchen", FreeRule::MapServer).unwrap_err().to_string();
        assert_eq!(
            e,
            "unknown world 'kitchen' (built-in: cave, hospital, avz; gen:KIND:SEED with KIND one of \
             office, corridor, loop, aliasing, clutter, hall; or a path to a map_server .yaml or a \
             world.toml)"
        );
        let e = resolve_world("/nonexistent/m.yaml", FreeRule::MapServer).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/m.yaml"), "{e}");
        let e = resolve_world("/nonexistent/world.toml", FreeRule::MapServer).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/world.toml"), "{e}");
    }

    #[test]
    fn world_toml_errors() {
        let good = "name = \"x\"\nmap = \"m.yaml\"\nstart = { x_m = 1.0, y_m = 2.0, theta_deg = 90.0 }\n";
        let t = WorldToml::parse(good, "w.toml").unwrap();
        assert!((t.start_pose().theta_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let e = WorldToml::parse(&format!("{good}colour = 1\n"), "w.toml").unwrap_err();
        assert!(e.to_string().starts_with("w.toml: ") && e.to_string().contains("colour"), "{e}");
        let e = WorldToml::parse(&good.replace("map = \"m.yaml\"\n", ""), "w.toml").unwrap_err();
        assert!(e.to_string().contains("map"), "{e}");
        let e = WorldToml::parse(&good.replace("1.0", "nan"), "w.toml").unwrap_err();
        assert!(e.to_string().contains("finite"), "{e}");
        // A start inside an obstacle (outside the cave image) is rejected.
        let world = resolve_world("cave", FreeRule::MapServer).unwrap().world;
        let bad = good.replace("x_m = 1.0", "x_m = -1.0");
        let e = WorldToml::parse(&bad, "w.toml")
            .unwrap()
            .into_spec(world, "w.toml", WorldSource::Builtin)
            .unwrap_err();
        assert!(e.to_string().contains("not in the free space"), "{e}");
    }

    #[test]
    fn corrupt_embedded_image_is_an_error() {
        let b = &BUILTINS[0];
        let e = World::from_bytes("cave", b.yaml, &b.image[..b.image.len() / 2], FreeRule::MapServer);
        assert!(matches!(e, Err(WorldError::Image { .. })), "{e:?}");
        let e = World::from_bytes("cave", b.yaml, b"garbage", FreeRule::MapServer).unwrap_err();
        assert!(e.to_string().contains("stage_cave.png"), "{e}");
    }
}

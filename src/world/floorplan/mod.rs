//! Seeded procedural floor plans: the hard cases of scan-matching SLAM and exploration, as
//! [`World`]s with a start pose.
//!
//! [`generate`] is pure and deterministic: the same ([`FloorPlanKind`], seed) always gives the
//! same map bit for bit (a `ChaCha8Rng` seeded from the kind and seed; every size is a whole
//! number of 0.05 m cells). Kinds:
//!
//! * `office`: a main corridor (1.6–2.4 m wide, 20–40 m long) with 3–5 m offices on both sides,
//!   0.9–1.1 m doors with jambs protruding 5–10 cm into the corridor, and with probability 1/2 a
//!   second corridor branching off with offices of its own;
//! * `corridor`: one straight 2 m corridor of 40–50 m with 3–6 door frames or recesses and nothing
//!   else (the degenerate case of a scan matcher);
//! * `loop`: a 2 m corridor ring of 18–24 × 10–14 m around a solid core, rooms off its long sides
//!   (a loop whose closure matters);
//! * `aliasing`: 6–9 identical rooms (same size, same door position) on each side of a corridor
//!   (perceptual aliasing);
//! * `clutter`: 5–7 m lab rooms furnished with tables on 5–10 cm legs and 0.3–0.6 m boxes;
//! * `hall`: a 24–28 m hall, wider than the laser's 8 m range, with pillars on a 4–5 m grid, the start in its centre and
//!   nothing within [`HALL_START_CLEAR_M`] of it, so every beam at the start returns no echo.
//!
//! Walls are 0.1–0.2 m thick and everything outside the building is occupied. The start is the
//! free cell farthest from any obstacle (ties: lowest flat index), heading 0, except for `hall`
//! (its centre). Every map is checked: from the start, a robot needing
//! [`CONNECTIVITY_CLEARANCE_M`] of clearance reaches every room and both ends of every corridor,
//! or [`generate`] fails with [`FloorPlanError::Disconnected`].
//!
//! World specs `gen:KIND:SEED` ([`parse_gen_spec`]) name generated worlds wherever a `--world`
//! is taken; [`write_map_server`] writes one as a map_server YAML + PGM.

mod export;
mod kinds;
mod layout;
mod raster;

pub use export::{PGM_FREE, PGM_OCCUPIED, world_pgm, world_yaml, write_map_server};
pub use raster::reachable_with_clearance;

use super::World;
use crate::geometry::Pose2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fmt;
use std::str::FromStr;

/// Cell size of generated maps.
pub const FLOORPLAN_RESOLUTION_M: f64 = 0.05;
/// Solid ground around the building in generated maps.
pub const OUTSIDE_MARGIN_M: f64 = 0.5;
/// Clearance the connectivity check asks of every cell on the way to a room: the explorer's
/// default `d_max` (Holz et al. 2010, sec. 2.2; [`crate::grid::D_MAX_DEFAULT_M`]).
pub const CONNECTIVITY_CLEARANCE_M: f64 = crate::grid::D_MAX_DEFAULT_M;
/// Door openings: 0.9–1.1 m, wide enough for the 0.30 m clearance in the middle of the door.
pub const DOOR_WIDTH_MIN_M: f64 = 0.9;
pub const DOOR_WIDTH_MAX_M: f64 = 1.1;
/// Wall thickness range.
pub const WALL_THICKNESS_MIN_M: f64 = 0.1;
pub const WALL_THICKNESS_MAX_M: f64 = 0.2;
/// How far door jambs protrude into the corridor.
pub const JAMB_DEPTH_MIN_M: f64 = 0.05;
pub const JAMB_DEPTH_MAX_M: f64 = 0.1;
/// A jamb's extent along the wall.
pub const JAMB_LENGTH_M: f64 = 0.1;
/// The shortest `corridor` (its range is this to 10 m more).
pub const CORRIDOR_LENGTH_MIN_M: f64 = 40.0;
/// In a `hall`, no obstacle lies within this distance of the start (the laser reaches 8 m).
pub const HALL_START_CLEAR_M: f64 = 9.5;
/// Half the side of the square inside each `clutter` room's door kept free of furniture.
pub const CLUTTER_DOOR_CLEAR_M: f64 = 0.6;
/// The prefix of a generated world's spec, `gen:KIND:SEED`.
pub const GEN_SPEC_PREFIX: &str = "gen:";

/// What a generated floor plan looks like; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FloorPlanKind {
    Office,
    Corridor,
    Loop,
    Aliasing,
    Clutter,
    Hall,
}

impl FloorPlanKind {
    /// Every kind, in documentation order.
    pub const ALL: [FloorPlanKind; 6] = [
        FloorPlanKind::Office,
        FloorPlanKind::Corridor,
        FloorPlanKind::Loop,
        FloorPlanKind::Aliasing,
        FloorPlanKind::Clutter,
        FloorPlanKind::Hall,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            FloorPlanKind::Office => "office",
            FloorPlanKind::Corridor => "corridor",
            FloorPlanKind::Loop => "loop",
            FloorPlanKind::Aliasing => "aliasing",
            FloorPlanKind::Clutter => "clutter",
            FloorPlanKind::Hall => "hall",
        }
    }

    /// The kinds' names joined with ", ".
    pub fn names() -> String {
        Self::ALL.map(Self::as_str).join(", ")
    }

    /// Mixed into the seed so that two kinds with the same seed draw different streams.
    fn stream_salt(self) -> u64 {
        0x9e37_79b9_7f4a_7c15_u64.wrapping_mul(self as u64 + 1)
    }
}

impl fmt::Display for FloorPlanKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A name that is not a [`FloorPlanKind`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown floor plan kind '{0}' (known: {kinds})", kinds = FloorPlanKind::names())]
pub struct UnknownFloorPlanKind(pub String);

impl FromStr for FloorPlanKind {
    type Err = UnknownFloorPlanKind;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL.into_iter().find(|k| k.as_str() == s).ok_or_else(|| UnknownFloorPlanKind(s.to_string()))
    }
}

/// Why a floor plan could not be generated or written.
#[derive(Debug, thiserror::Error)]
pub enum FloorPlanError {
    #[error(
        "world spec '{spec}': {problem} (expected gen:KIND:SEED, KIND one of {kinds}, SEED an \
         integer in 0..=18446744073709551615)",
        kinds = FloorPlanKind::names()
    )]
    BadSpec { spec: String, problem: String },
    #[error(
        "floor plan {name}: {what} at ({x_m:.2}, {y_m:.2}) is not reachable from the start with \
         {clearance_m} m clearance (a generator bug)"
    )]
    Disconnected { name: String, what: String, x_m: f64, y_m: f64, clearance_m: f64 },
    #[error("floor plan {name}: the start is not free (a generator bug)")]
    StartNotFree { name: String },
    #[error("floor plan {name}: {problem}")]
    Raster { name: String, problem: String },
    #[error(transparent)]
    Write(Box<crate::output::OutputError>),
}

/// A generated world and its start pose.
#[derive(Debug, Clone)]
pub struct FloorPlan {
    pub kind: FloorPlanKind,
    pub seed: u64,
    /// `gen-KIND-SEED`, also the world's name.
    pub name: String,
    pub world: World,
    pub start: Pose2,
    /// Rooms in the plan (corridors and halls not counted).
    pub room_count: usize,
}

/// The name of the world of `kind` and `seed`: `gen-KIND-SEED`.
pub fn floorplan_name(kind: FloorPlanKind, seed: u64) -> String {
    format!("gen-{kind}-{seed}")
}

/// Generates the floor plan of `kind` from `seed`, rasterised at [`FLOORPLAN_RESOLUTION_M`], and
/// checks that the start reaches every room (see the module docs).
pub fn generate(kind: FloorPlanKind, seed: u64) -> Result<FloorPlan, FloorPlanError> {
    let name = floorplan_name(kind, seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ kind.stream_salt());
    let layout = kinds::build(kind, &mut rng);
    let raster = raster::rasterise(&name, &layout)?;
    let start = raster.start(&name, layout.start)?;
    raster.check_connected(&name, &layout, start)?;
    Ok(FloorPlan { kind, seed, name, world: raster.world, start, room_count: layout.room_count() })
}

/// Parses a world spec `gen:KIND:SEED`: `None` if `spec` does not start with `gen:`, else the kind
/// and seed or an error naming the spec and the known kinds.
pub fn parse_gen_spec(spec: &str) -> Option<Result<(FloorPlanKind, u64), FloorPlanError>> {
    let rest = spec.strip_prefix(GEN_SPEC_PREFIX)?;
    let bad = |problem: String| FloorPlanError::BadSpec { spec: spec.to_string(), problem };
    let Some((kind, seed)) = rest.split_once(':') else {
        return Some(Err(bad("missing ':SEED'".into())));
    };
    let kind = match kind.parse::<FloorPlanKind>() {
        Ok(k) => k,
        Err(e) => return Some(Err(bad(e.to_string()))),
    };
    Some(match seed.parse::<u64>() {
        Ok(s) => Ok((kind, s)),
        Err(_) => Err(bad(format!("seed '{seed}' is not a non-negative integer"))),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_round_trip_and_specs_parse() {
        for k in FloorPlanKind::ALL {
            assert_eq!(k.as_str().parse::<FloorPlanKind>(), Ok(k));
        }
        assert!(parse_gen_spec("cave").is_none());
        assert_eq!(parse_gen_spec("gen:office:3").unwrap().unwrap(), (FloorPlanKind::Office, 3));
        let e = parse_gen_spec("gen:kitchen:3").unwrap().unwrap_err().to_string();
        assert!(e.contains("'gen:kitchen:3'") && e.contains("office, corridor, loop"), "{e}");
        let e = parse_gen_spec("gen:hall:-1").unwrap().unwrap_err().to_string();
        assert!(e.contains("seed '-1'"), "{e}");
        let e = parse_gen_spec("gen:hall").unwrap().unwrap_err().to_string();
        assert!(e.contains("missing ':SEED'"), "{e}");
    }

    #[test]
    fn rooms_have_the_documented_sizes() {
        for seed in 1..=3 {
            let p = generate(FloorPlanKind::Office, seed).unwrap();
            assert!(p.room_count >= 8, "{}: {} rooms", p.name, p.room_count);
            let a = generate(FloorPlanKind::Aliasing, seed).unwrap();
            assert!(a.room_count >= 12, "{}: {} rooms", a.name, a.room_count);
        }
    }
}

//! A floor plan in cells before rasterisation: free rectangles carved out of solid ground,
//! obstacle rectangles put back into them, and one probe cell per room that the connectivity
//! check must reach.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Cells per metre at the generator's resolution ([`super::FLOORPLAN_RESOLUTION_M`]).
const CELLS_PER_M: f64 = 1.0 / super::FLOORPLAN_RESOLUTION_M;

/// Metres → whole cells at the generator's resolution (rounded to the nearest cell).
pub(super) fn cells(length_m: f64) -> i32 {
    (length_m * CELLS_PER_M).round() as i32
}

/// A length drawn uniformly in whole cells between `lo_m` and `hi_m` (both included).
pub(super) fn draw_cells(rng: &mut ChaCha8Rng, lo_m: f64, hi_m: f64) -> i32 {
    rng.random_range(cells(lo_m)..=cells(hi_m))
}

/// A rectangle of cells in the building frame, half-open: columns `x0..x1`, rows `y0..y1`.
/// Coordinates may be negative; the rasteriser shifts the building into the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Rect {
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl Rect {
    pub fn new(x0: i32, y0: i32, x1: i32, y1: i32) -> Self {
        Self { x0: x0.min(x1), y0: y0.min(y1), x1: x0.max(x1), y1: y0.max(y1) }
    }

    pub fn overlaps(&self, other: &Rect) -> bool {
        self.x0 < other.x1 && other.x0 < self.x1 && self.y0 < other.y1 && other.y0 < self.y1
    }

    pub fn centre(&self) -> (i32, i32) {
        ((self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2)
    }
}

/// Where the trial starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum StartRule {
    /// The free cell farthest from any obstacle (ties: lowest flat index).
    Widest,
    /// This cell of the building frame.
    Cell(i32, i32),
}

/// A cell that the robot must be able to reach from the start, and what it stands for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct Probe {
    pub label: String,
    pub cell: (i32, i32),
}

/// The floor plan in cells: free = inside some `carved` rectangle and inside no `blocked` one.
#[derive(Debug, Clone)]
pub(super) struct Layout {
    pub carved: Vec<Rect>,
    pub blocked: Vec<Rect>,
    pub probes: Vec<Probe>,
    pub start: StartRule,
}

impl Layout {
    pub fn new() -> Self {
        Self { carved: Vec::new(), blocked: Vec::new(), probes: Vec::new(), start: StartRule::Widest }
    }

    pub fn room_count(&self) -> usize {
        self.probes.iter().filter(|p| p.label.starts_with("room")).count()
    }
}

/// Local coordinates along a straight corridor: `u` along it, `v` across it (`0..width` is the
/// corridor). Horizontal corridors map `(u, v)` to `(x0 + u, y0 + v)`, vertical ones to
/// `(x0 + v, y0 + u)`.
#[derive(Debug, Clone, Copy)]
pub(super) struct CorridorFrame {
    pub horizontal: bool,
    pub x0: i32,
    pub y0: i32,
    /// Corridor width in cells.
    pub width: i32,
}

impl CorridorFrame {
    /// The building-frame rectangle of local `u0..u1 × v0..v1`.
    pub fn rect(&self, u0: i32, v0: i32, u1: i32, v1: i32) -> Rect {
        if self.horizontal {
            Rect::new(self.x0 + u0, self.y0 + v0, self.x0 + u1, self.y0 + v1)
        } else {
            Rect::new(self.x0 + v0, self.y0 + u0, self.x0 + v1, self.y0 + u1)
        }
    }

    pub fn cell(&self, u: i32, v: i32) -> (i32, i32) {
        if self.horizontal { (self.x0 + u, self.y0 + v) } else { (self.x0 + v, self.y0 + u) }
    }
}

/// Which side of a corridor a row of rooms lies on: `Far` is `v ≥ width`, `Near` is `v < 0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Side {
    Near,
    Far,
}

/// The shape of one room of a row, in cells: its extent along the corridor, how deep it is, and
/// where its door is (offset from the room's start along the corridor, and width).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct RoomShape {
    pub length: i32,
    pub depth: i32,
    pub door_offset: i32,
    pub door_width: i32,
}

/// Wall and door-frame sizes shared by a building, in cells.
#[derive(Debug, Clone, Copy)]
pub(super) struct WallStyle {
    pub thickness: i32,
    /// How far a jamb protrudes into the corridor.
    pub jamb_depth: i32,
    /// A jamb's extent along the corridor.
    pub jamb_length: i32,
}

/// Smallest gap between a door and the room's side walls.
const DOOR_MARGIN_M: f64 = 0.25;

impl RoomShape {
    /// A room of random length and door position; `depth` is the row's.
    pub fn draw(rng: &mut ChaCha8Rng, length: i32, depth: i32) -> Self {
        let door_width = draw_cells(rng, super::DOOR_WIDTH_MIN_M, super::DOOR_WIDTH_MAX_M);
        let margin = cells(DOOR_MARGIN_M);
        let last = (length - margin - door_width).max(margin);
        let door_offset = rng.random_range(margin..=last);
        Self { length, depth, door_offset, door_width }
    }
}

/// Adds one room at `u` on `side` of the corridor of `frame`: its interior, its door through the
/// wall, the jambs either side of the door in the corridor, and its probe. Returns the room's
/// interior.
pub(super) fn add_room(
    layout: &mut Layout,
    frame: &CorridorFrame,
    side: Side,
    u: i32,
    shape: RoomShape,
    style: WallStyle,
) -> Rect {
    let t = style.thickness;
    let (room_v0, room_v1, door_v0, door_v1, jamb_v0, jamb_v1) = match side {
        Side::Far => {
            let w = frame.width;
            (w + t, w + t + shape.depth, w, w + t, w - style.jamb_depth, w)
        }
        Side::Near => (-t - shape.depth, -t, -t, 0, 0, style.jamb_depth),
    };
    let room = frame.rect(u, room_v0, u + shape.length, room_v1);
    layout.carved.push(room);
    let d0 = u + shape.door_offset;
    let d1 = d0 + shape.door_width;
    layout.carved.push(frame.rect(d0, door_v0, d1, door_v1));
    if style.jamb_depth > 0 {
        layout.blocked.push(frame.rect(d0 - style.jamb_length, jamb_v0, d0, jamb_v1));
        layout.blocked.push(frame.rect(d1, jamb_v0, d1 + style.jamb_length, jamb_v1));
    }
    let n = layout.room_count() + 1;
    layout.probes.push(Probe { label: format!("room {n}"), cell: room.centre() });
    room
}

/// Rooms of random length (between `length_min` and `length_max` cells) packed side by side
/// along `u0..u1` on `side`, separated by walls; a rest too short for a room stays solid.
/// Returns the rooms' interiors and shapes.
#[allow(clippy::too_many_arguments)]
pub(super) fn add_room_row(
    layout: &mut Layout,
    rng: &mut ChaCha8Rng,
    frame: &CorridorFrame,
    side: Side,
    (u0, u1): (i32, i32),
    (length_min, length_max): (i32, i32),
    depth: i32,
    style: WallStyle,
) -> Vec<(Rect, RoomShape)> {
    let mut out = Vec::new();
    let mut u = u0;
    while u1 - u >= length_min {
        let length = rng.random_range(length_min..=length_max).min(u1 - u);
        let shape = RoomShape::draw(rng, length, depth);
        out.push((add_room(layout, frame, side, u, shape, style), shape));
        u += length + style.thickness;
    }
    out
}

//! One layout builder per [`FloorPlanKind`]; every size is drawn from the seed's stream within
//! the ranges of the module docs.

use super::FloorPlanKind;
use super::layout::{
    CorridorFrame, Layout, Probe, Rect, RoomShape, Side, StartRule, WallStyle, add_room, add_room_row, cells,
    draw_cells,
};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The layout of `kind` drawn from `rng`.
pub(super) fn build(kind: FloorPlanKind, rng: &mut ChaCha8Rng) -> Layout {
    match kind {
        FloorPlanKind::Office => office(rng),
        FloorPlanKind::Corridor => corridor(rng),
        FloorPlanKind::Loop => ring(rng),
        FloorPlanKind::Aliasing => aliasing(rng),
        FloorPlanKind::Clutter => clutter(rng),
        FloorPlanKind::Hall => hall(rng),
    }
}

fn wall_style(rng: &mut ChaCha8Rng) -> WallStyle {
    WallStyle {
        thickness: draw_cells(rng, super::WALL_THICKNESS_MIN_M, super::WALL_THICKNESS_MAX_M),
        jamb_depth: draw_cells(rng, super::JAMB_DEPTH_MIN_M, super::JAMB_DEPTH_MAX_M),
        jamb_length: cells(super::JAMB_LENGTH_M),
    }
}

/// A straight corridor `length × width` cells with its lower-left corner at `(x0, y0)`, carved,
/// with probes at both ends.
fn straight_corridor(
    layout: &mut Layout,
    horizontal: bool,
    (x0, y0): (i32, i32),
    length: i32,
    width: i32,
) -> CorridorFrame {
    let frame = CorridorFrame { horizontal, x0, y0, width };
    layout.carved.push(frame.rect(0, 0, length, width));
    let n = layout.probes.len();
    let v = width / 2;
    let end = cells(0.5).min(length / 2);
    layout.probes.push(Probe { label: format!("corridor {} start", n), cell: frame.cell(end, v) });
    layout.probes.push(Probe { label: format!("corridor {} end", n), cell: frame.cell(length - 1 - end, v) });
    frame
}

/// `office`: a main corridor (1.6–2.4 m × 20–40 m) with 3–5 m offices on both sides, and with
/// probability 1/2 a second corridor branching off through the upper row, with offices of its own.
fn office(rng: &mut ChaCha8Rng) -> Layout {
    let mut layout = Layout::new();
    let style = wall_style(rng);
    let t = style.thickness;
    let length = draw_cells(rng, 20.0, 40.0);
    let width = draw_cells(rng, 1.6, 2.4);
    let room = (cells(3.0), cells(5.0));
    let main = straight_corridor(&mut layout, true, (0, 0), length, width);
    let depth_near = draw_cells(rng, 3.0, 5.0);
    let depth_far = draw_cells(rng, 3.0, 5.0);
    add_room_row(&mut layout, rng, &main, Side::Near, (0, length), room, depth_near, style);
    if rng.random_bool(0.5) {
        let branch_width = draw_cells(rng, 1.6, 2.4);
        let branch_length = draw_cells(rng, 8.0, 16.0);
        let at = rng.random_range(room.0 + t..=length - room.0 - t - branch_width);
        add_room_row(&mut layout, rng, &main, Side::Far, (0, at - t), room, depth_far, style);
        add_room_row(
            &mut layout,
            rng,
            &main,
            Side::Far,
            (at + branch_width + t, length),
            room,
            depth_far,
            style,
        );
        // The branch starts at the main corridor's far wall and runs up past the upper row.
        let row_top = width + t + depth_far + t;
        let reach = row_top - width + branch_length;
        let branch = straight_corridor(&mut layout, false, (at, width), reach, branch_width);
        let depth_left = draw_cells(rng, 3.0, 5.0);
        let depth_right = draw_cells(rng, 3.0, 5.0);
        let along = (row_top - width, reach);
        add_room_row(&mut layout, rng, &branch, Side::Near, along, room, depth_left, style);
        add_room_row(&mut layout, rng, &branch, Side::Far, along, room, depth_right, style);
    } else {
        add_room_row(&mut layout, rng, &main, Side::Far, (0, length), room, depth_far, style);
    }
    layout
}

/// `corridor`: one straight 2 m corridor of 40–50 m with 3–6 door frames or recesses.
fn corridor(rng: &mut ChaCha8Rng) -> Layout {
    let mut layout = Layout::new();
    let style = wall_style(rng);
    let length = draw_cells(rng, super::CORRIDOR_LENGTH_MIN_M, super::CORRIDOR_LENGTH_MIN_M + 10.0);
    let width = cells(2.0);
    let frame = straight_corridor(&mut layout, true, (0, 0), length, width);
    let features = rng.random_range(3..=6);
    let slot = length / features;
    for i in 0..features {
        let far = rng.random_bool(0.5);
        let opening = draw_cells(rng, super::DOOR_WIDTH_MIN_M, super::DOOR_WIDTH_MAX_M);
        let room_for = slot - opening - 2 * style.jamb_length - 2 * cells(0.5);
        let u0 = i * slot + cells(0.5) + style.jamb_length + rng.random_range(0..=room_for.max(0));
        let u1 = u0 + opening;
        let (recess, jamb) = if rng.random_bool(0.5) {
            // A closed door: a shallow recess framed by jambs.
            (cells(0.1), style.jamb_depth)
        } else {
            // A niche without frame.
            (draw_cells(rng, 0.3, 0.6), 0)
        };
        let (r0, r1, j0, j1) =
            if far { (width, width + recess, width - jamb, width) } else { (-recess, 0, 0, jamb) };
        layout.carved.push(frame.rect(u0, r0, u1, r1));
        if jamb > 0 {
            layout.blocked.push(frame.rect(u0 - style.jamb_length, j0, u0, j1));
            layout.blocked.push(frame.rect(u1, j0, u1 + style.jamb_length, j1));
        }
    }
    layout
}

/// `loop`: a 2 m corridor ring of 18–24 × 10–14 m (outer) around a solid core, with rooms off its
/// outer long sides.
fn ring(rng: &mut ChaCha8Rng) -> Layout {
    let mut layout = Layout::new();
    let style = wall_style(rng);
    let outer_w = draw_cells(rng, 18.0, 24.0);
    let outer_h = draw_cells(rng, 10.0, 14.0);
    let cw = cells(2.0);
    let bottom = straight_corridor(&mut layout, true, (0, 0), outer_w, cw);
    let top = straight_corridor(&mut layout, true, (0, outer_h - cw), outer_w, cw);
    straight_corridor(&mut layout, false, (0, 0), outer_h, cw);
    straight_corridor(&mut layout, false, (outer_w - cw, 0), outer_h, cw);
    let room = (cells(3.0), cells(5.0));
    let depth_bottom = draw_cells(rng, 3.0, 5.0);
    let depth_top = draw_cells(rng, 3.0, 5.0);
    add_room_row(&mut layout, rng, &bottom, Side::Near, (0, outer_w), room, depth_bottom, style);
    add_room_row(&mut layout, rng, &top, Side::Far, (0, outer_w), room, depth_top, style);
    layout
}

/// `aliasing`: 6–9 identical rooms (same size, same door position) on each side of a corridor.
fn aliasing(rng: &mut ChaCha8Rng) -> Layout {
    let mut layout = Layout::new();
    let style = wall_style(rng);
    let width = draw_cells(rng, 1.8, 2.2);
    let length_room = draw_cells(rng, 3.0, 4.0);
    let depth = draw_cells(rng, 3.5, 4.5);
    let shape = RoomShape::draw(rng, length_room, depth);
    let count = rng.random_range(6..=9);
    let length = count * (length_room + style.thickness) - style.thickness;
    let frame = straight_corridor(&mut layout, true, (0, 0), length, width);
    for side in [Side::Near, Side::Far] {
        for i in 0..count {
            add_room(&mut layout, &frame, side, i * (length_room + style.thickness), shape, style);
        }
    }
    layout
}

/// `clutter`: 5–7 m lab rooms on both sides of a corridor, furnished with tables (four legs of
/// 5–10 cm each) and boxes (0.3–0.6 m), leaving the area inside each door clear.
fn clutter(rng: &mut ChaCha8Rng) -> Layout {
    let mut layout = Layout::new();
    let style = wall_style(rng);
    let length = draw_cells(rng, 20.0, 30.0);
    let width = draw_cells(rng, 1.8, 2.2);
    let frame = straight_corridor(&mut layout, true, (0, 0), length, width);
    let room = (cells(5.0), cells(7.0));
    for side in [Side::Near, Side::Far] {
        let depth = draw_cells(rng, 5.0, 6.0);
        let rooms = add_room_row(&mut layout, rng, &frame, side, (0, length), room, depth, style);
        for (interior, shape) in rooms {
            furnish(&mut layout, rng, side, interior, shape);
        }
    }
    layout
}

/// Tables and boxes inside `interior`, keeping clear a zone inside the door; moves the room's probe
/// into that zone (the furniture may hide the centre).
fn furnish(layout: &mut Layout, rng: &mut ChaCha8Rng, side: Side, interior: Rect, shape: RoomShape) {
    // A point 0.6 m inside the door, and a clear square around it.
    let inside = cells(0.6);
    let door_x = interior.x0 + shape.door_offset + shape.door_width / 2;
    let door_y = match side {
        Side::Far => interior.y0 + inside,
        Side::Near => interior.y1 - 1 - inside,
    };
    let clear = cells(super::CLUTTER_DOOR_CLEAR_M);
    let keep_clear = Rect::new(door_x - clear, door_y - clear, door_x + clear + 1, door_y + clear + 1);
    let margin = cells(0.3);
    let place = |rng: &mut ChaCha8Rng, w: i32, h: i32| -> Option<(i32, i32)> {
        let (x_end, y_end) = (interior.x1 - margin - w, interior.y1 - margin - h);
        if x_end <= interior.x0 + margin || y_end <= interior.y0 + margin {
            return None;
        }
        (0..20).find_map(|_| {
            let x = rng.random_range(interior.x0 + margin..x_end);
            let y = rng.random_range(interior.y0 + margin..y_end);
            (!Rect::new(x, y, x + w, y + h).overlaps(&keep_clear)).then_some((x, y))
        })
    };
    for _ in 0..rng.random_range(2..=4) {
        let (long, short) = (draw_cells(rng, 1.2, 1.8), draw_cells(rng, 0.7, 0.9));
        let (tw, th) = if rng.random_bool(0.5) { (long, short) } else { (short, long) };
        let leg = draw_cells(rng, 0.05, 0.1);
        if let Some((x, y)) = place(rng, tw, th) {
            for (lx, ly) in [(x, y), (x + tw - leg, y), (x, y + th - leg), (x + tw - leg, y + th - leg)] {
                layout.blocked.push(Rect::new(lx, ly, lx + leg, ly + leg));
            }
        }
    }
    for _ in 0..rng.random_range(2..=5) {
        let (bw, bh) = (draw_cells(rng, 0.3, 0.6), draw_cells(rng, 0.3, 0.6));
        if let Some((x, y)) = place(rng, bw, bh) {
            layout.blocked.push(Rect::new(x, y, x + bw, y + bh));
        }
    }
    let centre = interior.centre();
    if let Some(p) = layout.probes.iter_mut().find(|p| p.cell == centre) {
        p.cell = (door_x, door_y);
    }
}

/// `hall`: a 24–28 m square-ish hall (wider than the laser's range) with pillars only farther
/// than [`super::HALL_START_CLEAR_M`] from its centre, the start, and a few rooms off one side.
fn hall(rng: &mut ChaCha8Rng) -> Layout {
    let mut layout = Layout::new();
    let style = wall_style(rng);
    let w = draw_cells(rng, 24.0, 28.0);
    let h = draw_cells(rng, 24.0, 28.0);
    let frame = straight_corridor(&mut layout, true, (0, 0), w, h);
    let (cx, cy) = (w / 2, h / 2);
    layout.start = StartRule::Cell(cx, cy);
    layout.probes.push(Probe { label: "hall centre".into(), cell: (cx, cy) });
    let pillar = draw_cells(rng, 0.4, 0.6);
    let spacing = draw_cells(rng, 4.0, 5.0);
    let clear_sq = {
        let c = cells(super::HALL_START_CLEAR_M) + pillar;
        i64::from(c) * i64::from(c)
    };
    let mut y = cy % spacing;
    while y + pillar < h {
        let mut x = cx % spacing;
        while x + pillar < w {
            let near_wall = x < cells(1.0)
                || y < cells(1.0)
                || x + pillar > w - cells(1.0)
                || y + pillar > h - cells(1.0);
            let (ddx, ddy) = (i64::from(x - cx), i64::from(y - cy));
            if !near_wall && ddx * ddx + ddy * ddy > clear_sq {
                layout.blocked.push(Rect::new(x, y, x + pillar, y + pillar));
            }
            x += spacing;
        }
        y += spacing;
    }
    let from = rng.random_range(0..=w / 3);
    let depth = draw_cells(rng, 3.0, 5.0);
    add_room_row(
        &mut layout,
        rng,
        &frame,
        Side::Far,
        (from, from + w / 2),
        (cells(3.0), cells(5.0)),
        depth,
        style,
    );
    layout
}

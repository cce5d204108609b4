//! The 8-connected digital line between two cells (Bresenham), for drawing and for marking.

/// Calls `visit(x, y)` for every cell of the 8-connected digital line from `(x0, y0)` to
/// `(x1, y1)`, both ends included, in order.
pub fn for_each_cell_on_line((x0, y0): (i64, i64), (x1, y1): (i64, i64), mut visit: impl FnMut(i64, i64)) {
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let (mut x, mut y, mut err) = (x0, y0, dx + dy);
    loop {
        visit(x, y);
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_8_connected_and_include_both_ends() {
        let mut cells = Vec::new();
        for_each_cell_on_line((0, 0), (5, -2), |x, y| cells.push((x, y)));
        assert_eq!(cells.first(), Some(&(0, 0)));
        assert_eq!(cells.last(), Some(&(5, -2)));
        assert_eq!(cells.len(), 6);
        assert!(cells.windows(2).all(|w| (w[1].0 - w[0].0).abs() <= 1 && (w[1].1 - w[0].1).abs() <= 1));
    }

    #[test]
    fn away_from_the_origin_each_cell_is_the_ideal_line_rounded() {
        // Shallow, (3, 7) to (8, 5): y = 7 − 0.4 (x − 3) rounded, one cell per column.
        let mut shallow = Vec::new();
        for_each_cell_on_line((3, 7), (8, 5), |x, y| shallow.push((x, y)));
        assert_eq!(shallow, [(3, 7), (4, 7), (5, 6), (6, 6), (7, 5), (8, 5)]);
        // Steep, (−4, 2) to (−2, 8): x = −4 + (y − 2) / 3 rounded, one cell per row.
        let mut steep = Vec::new();
        for_each_cell_on_line((-4, 2), (-2, 8), |x, y| steep.push((x, y)));
        assert_eq!(steep, [(-4, 2), (-4, 3), (-3, 4), (-3, 5), (-3, 6), (-2, 7), (-2, 8)]);
        // Leftward, (8, 5) to (3, 7): y = 5 + 0.4 (8 − x) rounded.
        let mut leftward = Vec::new();
        for_each_cell_on_line((8, 5), (3, 7), |x, y| leftward.push((x, y)));
        assert_eq!(leftward, [(8, 5), (7, 5), (6, 6), (5, 6), (4, 7), (3, 7)]);
    }
}

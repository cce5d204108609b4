//! Line fits of a stored point's neighbourhood in the [`super::PointMap`]: its principal axes, the
//! normal of a line-like neighbourhood, and the face of a thin wall a point was seen on.

use crate::geometry::WorldPoint;

/// A neighbourhood is line-like, and its normal trusted, when the smaller covariance eigenvalue is
/// at most this fraction of the larger.
const LINE_EIGEN_RATIO_MAX: f64 = 0.05;

/// The principal axes of `points` (at least one): the larger and the smaller eigenvalue of their
/// scatter matrix (m², summed, not averaged), the major axis's direction and the centroid.
pub(super) fn principal_axes(points: &[WorldPoint]) -> (f64, f64, f64, WorldPoint) {
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.x_m).sum::<f64>() / n;
    let my = points.iter().map(|p| p.y_m).sum::<f64>() / n;
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p.x_m - mx, p.y_m - my);
        cxx += dx * dx;
        cxy += dx * dy;
        cyy += dy * dy;
    }
    let tr = cxx + cyy;
    let disc = ((cxx - cyy) * (cxx - cyy) + 4.0 * cxy * cxy).sqrt();
    (0.5 * (tr + disc), 0.5 * (tr - disc), 0.5 * (2.0 * cxy).atan2(cxx - cyy), WorldPoint::new(mx, my))
}

/// The unit normal of the line through `points` (principal component analysis) and their
/// centroid; the normal is `[0, 0]` when they are fewer than three or not line-like.
pub(super) fn line_normal(points: &[WorldPoint]) -> ([f64; 2], WorldPoint) {
    if points.len() < 3 {
        return ([0.0, 0.0], points.first().copied().unwrap_or(WorldPoint::new(0.0, 0.0)));
    }
    line_from_axes(principal_axes(points))
}

/// [`line_normal`] of points whose [`principal_axes`] are `axes`.
pub(super) fn line_from_axes(
    (l_max, l_min, major_rad, centroid): (f64, f64, f64, WorldPoint),
) -> ([f64; 2], WorldPoint) {
    if l_max <= 0.0 || l_min > LINE_EIGEN_RATIO_MAX * l_max {
        return ([0.0, 0.0], centroid);
    }
    // Perpendicular to the major axis.
    let (s, c) = major_rad.sin_cos();
    ([-s, c], centroid)
}

/// The normal and anchor of one face of a thin wall. A neighbourhood that holds both faces of a
/// wall thinner than the normal radius (two parallel lines a wall's thickness apart, each seen
/// from its own side) is not line-like; it is fitted again from the neighbours seen from the
/// same side of the wall as the point itself (`own_view`, split by the sign of the views across
/// the major axis of the neighbourhood's [`principal_axes`], `axes`). Without this every point of such a wall matched point to
/// point, which made a corridor look constrained along its length and pulled a scan driven
/// along it back onto the wall's discrete points: the estimate fell 0.15 m behind over 2 m of
/// corridor on `gen:loop:1` (seed 3), whose walls are 10 cm thick and whose far faces the robot
/// had seen from the rooms. `None` when the neighbourhood does not split so (a corner seen from
/// inside: every view lies on one side), when the point's side is not line-like either, or when
/// the point lies nearer the other side than its own side's line.
pub(super) fn same_face_normal(
    points: &[WorldPoint],
    views: &[[f64; 2]],
    (own_point, own_view): (WorldPoint, [f64; 2]),
    (l_max, _, major_rad, _): (f64, f64, f64, WorldPoint),
) -> Option<([f64; 2], WorldPoint)> {
    if points.len() < 3 || own_view == [0.0, 0.0] || l_max <= 0.0 {
        return None;
    }
    let (s, c) = major_rad.sin_cos();
    let across = |v: [f64; 2]| -s * v[0] + c * v[1];
    let own = across(own_view);
    if own == 0.0 {
        return None;
    }
    let (mut face, mut other) = ([WorldPoint::new(0.0, 0.0); 32], [WorldPoint::new(0.0, 0.0); 32]);
    let (mut m, mut o) = (0, 0);
    for (p, v) in points.iter().zip(views).take(face.len()) {
        if across(*v) * own > 0.0 {
            face[m] = *p;
            m += 1;
        } else {
            other[o] = *p;
            o += 1;
        }
    }
    if o == 0 {
        return None;
    }
    let (normal, anchor) = line_normal(&face[..m]);
    if normal == [0.0, 0.0] {
        return None;
    }
    // The point must lie on its face, nearer its line than the other side's points are: a view
    // that grazes the wall can name the wrong side, and a line through the other face would pull
    // the returns on this one by the wall's thickness.
    let (_, _, _, other_centroid) = principal_axes(&other[..o]);
    let distance =
        |q: WorldPoint| (normal[0] * (q.x_m - anchor.x_m) + normal[1] * (q.y_m - anchor.y_m)).abs();
    (distance(own_point) < distance(other_centroid)).then_some((normal, anchor))
}

//! [`HeadingReference`]: the building's wall directions as an absolute heading reference.
//!
//! Incremental scan matching lets the heading drift as a random walk: each scan is aligned to the
//! walls mapped last, and a wall first seen from a pose with a small heading error is mapped with
//! that error, levered by its range. Nothing in the point map remembers that the first room's
//! walls and the corridor's walls a hundred metres on are parallel. Most buildings are
//! rectilinear: their walls meet at right angles ("orthogonal SLAM": Nguyen, Harati and Siegwart,
//! IROS 2007). Where that holds, the directions of the walls the first scans see, modulo 90°,
//! are a reference that does not drift, and a scan whose walls lie within a fraction of a degree
//! of it tells the absolute heading.
//!
//! The reference is established from the first scans (the map frame is the first pose, so their
//! walls are known at their true directions) once enough straight wall has been seen and its
//! directions agree modulo 90°; it is never moved afterwards. A start whose walls never agree so
//! (furniture at odd angles beside rectilinear walls, wings that meet at other angles) may still
//! hold a few tight, well separated directions modulo 180° (an "Atlanta world"): when the
//! rectilinear test gives up, those become the reference ([`SEVERAL_MIN_DIRECTION_WALL_M`] and
//! the constants after it), and a later wall is compared with the nearest of them. Walls spread
//! over a few degrees (the Freiburg101 maps) establish nothing, and a building rectilinear only
//! in part gets the prior only where walls lie near the reference: a wall at another angle is
//! left out. The prior enters the ICP solve as a term on the heading (see
//! [`super::register_with_prior`]).

use crate::geometry::{WorldPoint, normalize_angle_rad};
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

/// A straight run of a scan's returns: consecutive beams within this distance of each other ...
pub const SEGMENT_MAX_GAP_M: f64 = 0.3;
/// ... whose perpendicular RMS about their fitted line stays within this many times the laser's
/// range noise ...
pub const SEGMENT_MAX_RMS_SIGMAS: f64 = 1.5;
/// ... the range noise taken as at least this (a noiseless simulated laser still rounds).
pub const SEGMENT_MIN_NOISE_M: f64 = 0.001;
/// ... and that spans at least this much with at least this many returns (after
/// [`SEGMENT_TRIM_POINTS`] at each end are dropped).
pub const SEGMENT_MIN_LENGTH_M: f64 = 0.8;
pub const SEGMENT_MIN_POINTS: usize = 8;
/// Returns dropped at each end of a segment before its direction is fitted: the returns next to
/// a corner belong half to the other wall.
pub const SEGMENT_TRIM_POINTS: usize = 2;
/// The reference is established once this much straight wall has been seen (about ten scans of
/// a room: one scan's walls fix their direction to 0.1–0.2°, more of them average that down) ...
pub const REFERENCE_MIN_WALL_M: f64 = 150.0;
/// ... with directions that agree modulo 90° this well (the mean resultant length of four times
/// the directions, weighted by length: 0.97 is a circular spread of about 3.5°) ...
pub const REFERENCE_MIN_CONCENTRATION: f64 = 0.97;
/// ... and never if they do not agree by the time this much has been seen (a few metres of
/// travel): the start is not rectilinear, and later scans' poses have drifted too far to found a
/// reference on.
pub const REFERENCE_GIVE_UP_WALL_M: f64 = 600.0;
/// A start whose walls never agree modulo 90° may still hold a few dominant directions (a
/// building whose wings meet at other angles, furniture at odd angles beside rectilinear walls:
/// an "Atlanta world", Schindler and Dellaert, CVPR 2004). When the rectilinear reference gives
/// up, the evidence gathered so far is searched for directions (modulo 180°) along which at least
/// this much wall lies within [`REFERENCE_TRIM_DEG`] ...
pub const SEVERAL_MIN_DIRECTION_WALL_M: f64 = 30.0;
/// ... at most this many of them, strongest first ...
pub const SEVERAL_MAX_DIRECTIONS: usize = 8;
/// ... each a tight bundle: of the wall within [`SEVERAL_ISOLATION_DEG`] of it, at least this
/// fraction lies within the trim, and no other direction lies that near. Walls spread over a few
/// degrees (a wall bent slightly, wings a degree or two apart, or drift smeared over the
/// evidence) are no reference: the prior would snap such a wall onto the wrong direction
/// (`ipa_Freiburg101_scan`, whose walls spread over −4°…0°, went 0.9° off with directions
/// 2° apart) ...
pub const SEVERAL_MIN_TIGHTNESS: f64 = 0.8;
pub const SEVERAL_ISOLATION_DEG: f64 = 5.0;
/// ... and they must hold at least this fraction of the wall seen, or the start is clutter
/// without dominant directions and no reference is established.
pub const SEVERAL_MIN_COVERED_FRACTION: f64 = 0.5;
/// The reference is the mean of the segments within this of the segments' circular mean
/// (modulo 90°), weighted by their information: a wall a few degrees off (furniture, a fit
/// spoilt by a corner) does not bend it.
pub const REFERENCE_TRIM_DEG: f64 = 1.0;
/// The weight of the prior against the scan's own residuals (`slam.heading_reference_weight`;
/// 0 switches it off). Over the 87 SLAM trials of `robustness.toml` (closest-rr, seeds 1–3)
/// against none: heading RMSE median 0.170° → 0.114°, ATE RMSE median 0.041 → 0.037 m and mean
/// 0.082 → 0.074 m, 51 → 54 trials within 0.05 m; 0.05 changed nothing, 0.2 and 1 (with a 1.5°
/// tolerance) gave much the same as 0.5 (README "SLAM").
pub const HEADING_REFERENCE_WEIGHT_DEFAULT: f64 = 0.5;
/// A wall contributes to the prior when its direction lies within this of the reference modulo
/// 90° at the predicted heading (more than the heading error over a trial with the prior). At
/// 1.5° a wall 1.5–3° off rectilinear (maps drawn from real scans have them) captured the heading
/// after a disturbance: `ipa_office_b` seed 3 went 2.3° off within 20 m (ATE 0.71 m; 0.044 m at
/// 0.75°).
pub const REFERENCE_TOLERANCE_DEG: f64 = 0.75;

/// One straight segment of a scan (robot frame): its direction (modulo π) and the information
/// its fit gives about that direction per unit residual weight (`Σ (t − t̄)²`, m²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanSegment {
    pub direction_rad: f64,
    pub length_m: f64,
    pub spread_m2: f64,
}

/// Running least-squares line fit.
#[derive(Default, Clone, Copy)]
struct LineFit {
    n: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    sxy: f64,
    syy: f64,
}

impl LineFit {
    fn add(&mut self, p: WorldPoint) {
        self.n += 1.0;
        self.sx += p.x_m;
        self.sy += p.y_m;
        self.sxx += p.x_m * p.x_m;
        self.sxy += p.x_m * p.y_m;
        self.syy += p.y_m * p.y_m;
    }

    /// Direction of the principal axis, the variance along it and across it (per point).
    fn fit(&self) -> (f64, f64, f64) {
        let (mx, my) = (self.sx / self.n, self.sy / self.n);
        let cxx = self.sxx / self.n - mx * mx;
        let cxy = self.sxy / self.n - mx * my;
        let cyy = self.syy / self.n - my * my;
        let direction = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
        let mean = 0.5 * (cxx + cyy);
        let half = (0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy).sqrt();
        (direction, mean + half, (mean - half).max(0.0))
    }
}

/// The straight segments of a scan's returns (in beam order), greedily grown.
pub fn scan_segments(points_in_robot: &[WorldPoint], range_noise_sigma_m: f64) -> Vec<ScanSegment> {
    let max_var = (SEGMENT_MAX_RMS_SIGMAS * range_noise_sigma_m.max(SEGMENT_MIN_NOISE_M)).powi(2);
    let mut out = Vec::new();
    let close = |from: usize, to: usize, out: &mut Vec<ScanSegment>| {
        // `from..=to` grew as one line; fit it without its ends.
        if to < from + 2 * SEGMENT_TRIM_POINTS + SEGMENT_MIN_POINTS - 1 {
            return;
        }
        let (a, b) = (from + SEGMENT_TRIM_POINTS, to - SEGMENT_TRIM_POINTS);
        let length_m = points_in_robot[a].distance_m(points_in_robot[b]);
        if length_m < SEGMENT_MIN_LENGTH_M {
            return;
        }
        let mut fit = LineFit::default();
        points_in_robot[a..=b].iter().for_each(|p| fit.add(*p));
        let (direction_rad, along, _) = fit.fit();
        out.push(ScanSegment { direction_rad, length_m, spread_m2: along * fit.n });
    };
    let mut fit = LineFit::default();
    let mut from = 0;
    for (i, &p) in points_in_robot.iter().enumerate() {
        if i > from && points_in_robot[i - 1].distance_m(p) <= SEGMENT_MAX_GAP_M {
            let mut grown = fit;
            grown.add(p);
            if grown.n < 3.0 || grown.fit().2 <= max_var {
                fit = grown;
                continue;
            }
        }
        if i > 0 {
            close(from, i - 1, &mut out);
        }
        fit = LineFit::default();
        fit.add(p);
        from = i;
    }
    if !points_in_robot.is_empty() {
        close(from, points_in_robot.len() - 1, &mut out);
    }
    out
}

/// `a` modulo `period`, in (−period / 2, period / 2].
fn wrap_modulo(a: f64, period: f64) -> f64 {
    let mut r = (a + 0.5 * period).rem_euclid(period) - 0.5 * period;
    if r <= -0.5 * period {
        r += period;
    }
    r
}

/// `a` modulo 90°, in (−45°, 45°].
fn wrap_quarter(a: f64) -> f64 {
    wrap_modulo(a, FRAC_PI_2)
}

/// `a` modulo 180°, in (−90°, 90°].
fn wrap_half(a: f64) -> f64 {
    wrap_modulo(a, std::f64::consts::PI)
}

/// The dominant directions (modulo 180°, strongest first) of `evidence` (direction, length,
/// spread), `wall_m` long in all; empty if they hold less than
/// [`SEVERAL_MIN_COVERED_FRACTION`] of it. Each is the densest window of
/// ±[`REFERENCE_TRIM_DEG`] (by wall length; ties to the earlier segment) among the segments not
/// yet taken, refined like the rectilinear reference: the length-weighted circular mean of the
/// window, then the spread-weighted mean of the segments within the trim of it, which are then
/// taken.
fn several_directions(evidence: &[(f64, f64, f64)], wall_m: f64) -> Vec<f64> {
    let trim = REFERENCE_TRIM_DEG.to_radians();
    let half: Vec<(f64, f64, f64)> = evidence.iter().map(|&(a, l, s)| (wrap_half(a), l, s)).collect();
    let mut taken = vec![false; half.len()];
    let (mut directions, mut covered_m) = (Vec::new(), 0.0);
    while directions.len() < SEVERAL_MAX_DIRECTIONS {
        let window = |centre: f64| {
            half.iter().zip(&taken).filter(move |&(&(a, _, _), &t)| !t && wrap_half(a - centre).abs() <= trim)
        };
        let mut best: Option<(f64, f64)> = None;
        for (&(a, _, _), _) in half.iter().zip(&taken).filter(|&(_, &t)| !t) {
            let length: f64 = window(a).map(|(&(_, l, _), _)| l).sum();
            if best.is_none_or(|(_, b)| length > b) {
                best = Some((a, length));
            }
        }
        let Some((centre, length)) = best.filter(|&(_, l)| l >= SEVERAL_MIN_DIRECTION_WALL_M) else { break };
        let isolation = SEVERAL_ISOLATION_DEG.to_radians();
        let near_m: f64 = half
            .iter()
            .filter(|&&(a, _, _)| wrap_half(a - centre).abs() <= isolation)
            .map(|&(_, l, _)| l)
            .sum();
        let crowded = directions.iter().any(|&d: &f64| wrap_half(d - centre).abs() <= isolation);
        if crowded || length < SEVERAL_MIN_TIGHTNESS * near_m {
            // Not a direction: set its window aside and look for the next one.
            for (i, &(a, _, _)) in half.iter().enumerate() {
                if wrap_half(a - centre).abs() <= trim {
                    taken[i] = true;
                }
            }
            continue;
        }
        let (c, s) = window(centre).fold((0.0, 0.0), |(c, s), (&(a, l, _), _)| {
            let d = wrap_half(a - centre);
            (c + l * (2.0 * d).cos(), s + l * (2.0 * d).sin())
        });
        let mean = wrap_half(centre + s.atan2(c) / 2.0);
        let (mut w, mut wd) = (0.0, 0.0);
        for (i, &(a, l, spread)) in half.iter().enumerate() {
            let d = wrap_half(a - mean);
            if !taken[i] && d.abs() <= trim {
                w += spread;
                wd += spread * d;
                taken[i] = true;
                covered_m += l;
            }
        }
        if w <= 0.0 {
            break;
        }
        directions.push(wrap_half(mean + wd / w));
    }
    if covered_m < SEVERAL_MIN_COVERED_FRACTION * wall_m {
        directions.clear();
    }
    directions
}

/// A prior on the heading: the heading that puts the scan's near-reference walls on the
/// reference, and its information (per unit residual weight, m²; multiply by `1 / σ²`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingPrior {
    pub heading_rad: f64,
    pub information: f64,
}

/// What the reference did over a trial.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HeadingReferenceStats {
    /// The established reference (map frame, degrees), if one was: modulo 90°, or the strongest
    /// of several directions modulo 180°.
    pub reference_deg: Option<f64>,
    /// Registrations whose heading the walls near the reference took part in.
    pub registrations_with_prior: u64,
}

/// The established reference direction (map frame, modulo 90°), or the evidence gathered so far.
#[derive(Debug, Clone, Default)]
pub struct HeadingReference {
    reference_rad: Option<f64>,
    /// Established from several directions (modulo 180°) instead of one modulo 90°: all of them,
    /// strongest first (`reference_rad` is the first).
    several_rad: Vec<f64>,
    /// Until established: every segment seen, as (direction in the map frame, not wrapped;
    /// length; spread).
    evidence: Vec<(f64, f64, f64)>,
    wall_m: f64,
    /// The first scans' walls never agreed: no reference for this trial.
    given_up: bool,
}

impl HeadingReference {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn reference_rad(&self) -> Option<f64> {
        self.reference_rad
    }

    /// Whether scans still matter to it: it is established or still gathering evidence (it has
    /// not given up on a start that is not rectilinear).
    pub fn is_active(&self) -> bool {
        !self.given_up
    }

    /// Gathers the segments of a scan registered at `heading_rad` until the reference is
    /// established.
    pub fn observe(&mut self, segments: &[ScanSegment], heading_rad: f64) {
        if self.reference_rad.is_some() || self.given_up {
            return;
        }
        if self.wall_m > REFERENCE_GIVE_UP_WALL_M {
            self.several_rad = several_directions(&self.evidence, self.wall_m);
            self.reference_rad = self.several_rad.first().copied();
            self.given_up = self.reference_rad.is_none();
            self.evidence = Vec::new();
            return;
        }
        for s in segments {
            self.evidence.push((s.direction_rad + heading_rad, s.length_m, s.spread_m2));
            self.wall_m += s.length_m;
        }
        if self.wall_m < REFERENCE_MIN_WALL_M {
            return;
        }
        let (c, s) = self.evidence.iter().fold((0.0, 0.0), |(c, s), &(a, l, _)| {
            let a = wrap_quarter(a);
            (c + l * (4.0 * a).cos(), s + l * (4.0 * a).sin())
        });
        if c.hypot(s) / self.wall_m < REFERENCE_MIN_CONCENTRATION {
            return;
        }
        let mean = s.atan2(c) / 4.0;
        let (mut w, mut wd) = (0.0, 0.0);
        for &(a, _, spread) in &self.evidence {
            let d = wrap_quarter(wrap_quarter(a) - mean);
            if d.abs() <= REFERENCE_TRIM_DEG.to_radians() {
                w += spread;
                wd += spread * d;
            }
        }
        if w > 0.0 {
            self.reference_rad = Some(wrap_quarter(mean + wd / w));
            self.evidence = Vec::new();
        }
    }

    /// The prior of a scan with `segments` predicted at `heading_rad`, if the reference is
    /// established and some of its walls lie near it.
    pub fn prior(&self, segments: &[ScanSegment], heading_rad: f64) -> Option<HeadingPrior> {
        let reference = self.reference_rad?;
        let tolerance = REFERENCE_TOLERANCE_DEG.to_radians();
        let (mut w, mut wd) = (0.0, 0.0);
        for s in segments {
            let d = if self.several_rad.is_empty() {
                wrap_quarter(s.direction_rad + heading_rad - reference)
            } else {
                // The nearest of the directions (ties: the stronger).
                let a = s.direction_rad + heading_rad;
                self.several_rad
                    .iter()
                    .map(|&r| wrap_half(a - r))
                    .fold(f64::INFINITY, |best, d| if d.abs() < best.abs() { d } else { best })
            };
            if d.abs() <= tolerance {
                w += s.spread_m2;
                wd += s.spread_m2 * d;
            }
        }
        (w > 0.0)
            .then(|| HeadingPrior { heading_rad: normalize_angle_rad(heading_rad - wd / w), information: w })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall(from: (f64, f64), to: (f64, f64), n: usize) -> Vec<WorldPoint> {
        (0..n)
            .map(|i| {
                let t = i as f64 / (n - 1) as f64;
                WorldPoint::new(from.0 + t * (to.0 - from.0), from.1 + t * (to.1 - from.1))
            })
            .collect()
    }

    #[test]
    fn a_corner_gives_two_perpendicular_segments() {
        let mut pts = wall((3.0, -2.0), (3.0, 2.0), 40);
        pts.extend(wall((2.95, 2.0), (-1.0, 2.0), 40));
        let s = scan_segments(&pts, 0.01);
        assert_eq!(s.len(), 2, "{s:?}");
        assert!(wrap_quarter(s[0].direction_rad - FRAC_PI_2).abs() < 1e-9);
        assert!(wrap_quarter(s[1].direction_rad).abs() < 1e-9);
    }

    #[test]
    fn the_prior_turns_a_scan_back_onto_the_reference() {
        let mut pts = wall((3.0, -2.0), (3.0, 2.0), 40);
        pts.extend(wall((2.95, 2.0), (-1.0, 2.0), 40));
        pts.extend(wall((-1.0, -2.0), (2.9, -2.0), 40));
        let s = scan_segments(&pts, 0.01);
        let mut r = HeadingReference::new();
        // About 10.6 m of wall per scan: the reference needs 15 scans of it.
        let wall_m: f64 = s.iter().map(|s| s.length_m).sum();
        let scans = (REFERENCE_MIN_WALL_M / wall_m).ceil() as usize;
        for _ in 0..scans {
            assert!(r.reference_rad().is_none());
            r.observe(&s, 0.0);
        }
        assert!(r.reference_rad().is_some_and(|a| a.abs() < 1e-9));
        let p = r.prior(&s, 0.5f64.to_radians()).expect("walls near the reference give a prior");
        assert!(p.heading_rad.abs() < 1e-9, "{p:?}");
        // Beyond the tolerance nothing is said.
        assert!(r.prior(&s, 1.0f64.to_radians()).is_none());
    }

    /// Walls at many angles (every 37°): neither a rectilinear reference nor, once the evidence
    /// passes the give-up length, several directions (none holds 30 m of the wall seen).
    #[test]
    fn walls_at_many_angles_establish_nothing() {
        let mut r = HeadingReference::new();
        for k in 0..400 {
            let a = (k as f64 * 37.0).to_radians();
            let pts = wall((0.0, 0.0), (3.0 * a.cos(), 3.0 * a.sin()), 40);
            r.observe(&scan_segments(&pts, 0.01), 0.0);
            if k == 20 {
                assert!(r.reference_rad().is_none() && r.is_active(), "still gathering");
            }
        }
        assert!(r.reference_rad().is_none());
        assert!(!r.is_active());
    }

    /// Walls along four directions that no single one modulo 90° explains (−9°, −1°, 81°, 89°:
    /// two wings 8° apart), 5 m each, and in every third scan 1.5 m of wall at 40°: the
    /// rectilinear test never passes, and when it gives up the four directions are the
    /// reference (the odd wall holds too little). A scan of them turned 0.5° gets its heading
    /// back; the wall at none of them says nothing.
    #[test]
    fn walls_along_several_directions_become_a_reference_of_them() {
        let at = |deg: f64, from: (f64, f64)| {
            let a = deg.to_radians();
            wall(from, (from.0 + 5.0 * a.cos(), from.1 + 5.0 * a.sin()), 60)
        };
        let mut pts = at(-9.0, (1.0, -6.0));
        pts.extend(at(-1.0, (1.0, -3.0)));
        pts.extend(at(81.0, (8.0, 0.0)));
        pts.extend(at(89.0, (11.0, 0.0)));
        let (c, s) = (40f64.to_radians().cos(), 40f64.to_radians().sin());
        let odd = wall((2.0, 4.0), (2.0 + 1.5 * c, 4.0 + 1.5 * s), 20);
        let s = scan_segments(&pts, 0.01);
        let with_odd = scan_segments(&[pts.clone(), odd.clone()].concat(), 0.01);
        assert_eq!((s.len(), with_odd.len()), (4, 5), "{with_odd:?}");
        let mut r = HeadingReference::new();
        for k in 0..200 {
            r.observe(if k % 3 == 0 { &with_odd } else { &s }, 0.0);
        }
        let mut found: Vec<f64> = r.several_rad.iter().map(|a| a.to_degrees()).collect();
        found.sort_by(f64::total_cmp);
        assert_eq!(found.len(), 4, "{found:?}");
        for (got, want) in found.iter().zip([-9.0, -1.0, 81.0, 89.0]) {
            assert!((got - want).abs() < 1e-6, "{found:?}");
        }
        assert!(r.is_active());
        let p = r.prior(&s, 0.5f64.to_radians()).expect("walls near the reference give a prior");
        assert!(p.heading_rad.abs() < 1e-9, "{p:?}");
        assert!(r.prior(&scan_segments(&odd, 0.01), 0.5f64.to_radians()).is_none());
    }

    /// Walls spread over a few degrees (−3.5°, −2.5°, −1.5°, −0.5°, 5 m each, as the
    /// Freiburg101 maps' walls spread) and one at 20° (so that they do not agree modulo 90°):
    /// no ±1° window of the four holds 80 % of the wall within ±5° of it, so they give no
    /// direction, where taking the densest windows would have given directions 2° apart for
    /// walls to snap onto wrongly; the 20° wall alone holds a fifth of the wall, too little.
    #[test]
    fn walls_spread_over_a_few_degrees_establish_nothing() {
        let mut pts = Vec::new();
        for (k, deg) in [-3.5f64, -2.5, -1.5, -0.5, 20.0].into_iter().enumerate() {
            let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
            let y = -6.0 + 3.0 * k as f64;
            pts.extend(wall((1.0, y), (1.0 + 5.0 * c, y + 5.0 * s), 60));
        }
        let s = scan_segments(&pts, 0.01);
        assert_eq!(s.len(), 5, "{s:?}");
        let wall_m: f64 = s.iter().map(|s| s.length_m).sum();
        let mut r = HeadingReference::new();
        for _ in 0..200 {
            r.observe(&s, 0.0);
        }
        assert!(r.reference_rad().is_none());
        assert!(!r.is_active());
        // The evidence as it stood at the give-up: the 20° wall is the only direction, and a
        // fifth of the wall.
        let scans = (REFERENCE_GIVE_UP_WALL_M / wall_m).floor() as usize + 1;
        let evidence: Vec<_> =
            (0..scans).flat_map(|_| s.iter().map(|s| (s.direction_rad, s.length_m, s.spread_m2))).collect();
        let total = scans as f64 * wall_m;
        assert!(several_directions(&evidence, total).is_empty());
        assert_eq!(several_directions(&evidence, total * 0.3).len(), 1, "the 20° wall is tight and alone");
    }
}

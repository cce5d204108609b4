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
//! directions agree modulo 90°; it is never moved afterwards. A start whose walls lie at many
//! angles never establishes one (the Freiburg101 maps, `ipa_lab_ipa`; Stage's cave, drawn in
//! pixels, does), and a building rectilinear only in part gets the prior only where walls lie
//! near the reference: a wall at another angle is left out. The prior enters the ICP solve as a term on the heading (see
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

/// `a` modulo 90°, in (−45°, 45°].
fn wrap_quarter(a: f64) -> f64 {
    let q = FRAC_PI_2;
    let mut r = (a + 0.5 * q).rem_euclid(q) - 0.5 * q;
    if r <= -0.5 * q {
        r += q;
    }
    r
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
    /// The established reference (map frame, modulo 90°, degrees), if one was.
    pub reference_deg: Option<f64>,
    /// Registrations whose heading the walls near the reference took part in.
    pub registrations_with_prior: u64,
}

/// The established reference direction (map frame, modulo 90°), or the evidence gathered so far.
#[derive(Debug, Clone, Default)]
pub struct HeadingReference {
    reference_rad: Option<f64>,
    /// Until established: every segment seen, as (direction in the map frame, length, spread).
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
            self.given_up = true;
            self.evidence = Vec::new();
            return;
        }
        for s in segments {
            self.evidence.push((wrap_quarter(s.direction_rad + heading_rad), s.length_m, s.spread_m2));
            self.wall_m += s.length_m;
        }
        if self.wall_m < REFERENCE_MIN_WALL_M {
            return;
        }
        let (c, s) = self
            .evidence
            .iter()
            .fold((0.0, 0.0), |(c, s), &(a, l, _)| (c + l * (4.0 * a).cos(), s + l * (4.0 * a).sin()));
        if c.hypot(s) / self.wall_m < REFERENCE_MIN_CONCENTRATION {
            return;
        }
        let mean = s.atan2(c) / 4.0;
        let (mut w, mut wd) = (0.0, 0.0);
        for &(a, _, spread) in &self.evidence {
            let d = wrap_quarter(a - mean);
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
            let d = wrap_quarter(s.direction_rad + heading_rad - reference);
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
        let p = r.prior(&s, 0.5f64.to_radians()).unwrap();
        assert!(p.heading_rad.abs() < 1e-9, "{p:?}");
        // Beyond the tolerance nothing is said.
        assert!(r.prior(&s, 1.0f64.to_radians()).is_none());
    }

    #[test]
    fn walls_at_many_angles_establish_nothing() {
        let mut r = HeadingReference::new();
        for k in 0..20 {
            let a = (k as f64 * 37.0).to_radians();
            let pts = wall((0.0, 0.0), (2.0 * a.cos(), 2.0 * a.sin()), 30);
            r.observe(&scan_segments(&pts, 0.01), 0.0);
        }
        assert!(r.reference_rad().is_none());
    }
}

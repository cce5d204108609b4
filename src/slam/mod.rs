//! SLAM: incremental ICP registration of each scan against a point-cloud map, starting from the
//! odometry prediction (Holz and Behnke, "Sancta simplicitas", ICRA 2010; Holz et al. 2010,
//! sec. 2.1).
//!
//! Per tick: predict the pose from the last estimate and the odometry increment; register the
//! scan's returns against the stored points (point-to-line ICP, see [`register`]); if the
//! registration passes its quality test, take its pose and add the scan's points that are new
//! (the minimum-distance rule of [`PointMap`]); otherwise keep the prediction, count a failure,
//! and add nothing, so that one bad scan never corrupts the map. The reflection grid is updated
//! by the localization node from the same accepted poses.

mod back_end;
mod block_cholesky;
mod config;
mod correlative;
mod elimination_order;
mod first_registration;
mod heading_reference;
mod icp;
mod line_fit;
mod odometry_calibration;
mod point_map;
mod pose_graph;
mod pose_uncertainty;
mod robust_kernel;
mod scan_points;
mod slam_stats;
#[cfg(test)]
mod sparse_cholesky;
#[cfg(test)]
mod tests_anchor_averaging;
#[cfg(test)]
mod tests_backend;
#[cfg(test)]
mod tests_heading;
#[cfg(test)]
mod tests_robust_kernel;
#[cfg(test)]
mod tests_sparse;
#[cfg(test)]
mod tests_thin_wall;

pub use back_end::{
    BackEnd, Correction, KEYFRAME_DISTANCE_M, KEYFRAME_ROTATION_DEG, LOOP_CHECK_EVERY_DEFAULT_M,
    LOOP_MAX_AMBIGUITY_DEFAULT, LOOP_MIN_SCORE_DEFAULT, LOOP_MIN_TRAVEL_DEFAULT_M,
    LOOP_SEARCH_HALF_ANGLE_DEFAULT_DEG, LOOP_SEARCH_HALF_WIDTH_DEFAULT_M, LOOP_SEARCH_RADIUS_DEFAULT_M,
    LoopClosureConfig, LoopClosureStats,
};
pub use config::*;
pub use correlative::{
    CORRELATIVE_AMBIGUITY_ANGLE_DEFAULT_DEG, CORRELATIVE_AMBIGUITY_DISTANCE_DEFAULT_M,
    CORRELATIVE_CUTOFF_SIGMAS_DEFAULT, CORRELATIVE_LEVELS_DEFAULT, CORRELATIVE_MAX_GRID_CELLS,
    CORRELATIVE_MIN_SCORE_DEFAULT, CORRELATIVE_RESOLUTION_DEFAULT_M, CORRELATIVE_SIGMA_DEFAULT_M,
    CorrelativeConfig, CorrelativeError, CorrelativeGrid, CorrelativeMatch, SearchWindow, match_scan,
};
pub use first_registration::FirstRegistration;
pub use heading_reference::{
    HEADING_REFERENCE_WEIGHT_DEFAULT, HeadingPrior, HeadingReference, HeadingReferenceStats, ScanSegment,
    scan_segments,
};
pub use icp::{IcpOutcome, PosePrior, information_per_inlier_min, register, register_with_prior};
pub use odometry_calibration::{
    CALIBRATION_MAX_DRIFT_RAD_PER_M, CALIBRATION_MAX_SCALE_ERROR, CALIBRATION_MEMORY_M,
    CALIBRATION_MIN_ALONG_INFORMATION, CALIBRATION_PRIOR_WEIGHT, OdometryCalibration, OdometryCorrection,
    observes_translation_along,
};
pub use point_map::{PointMap, Surface};
pub use pose_graph::{
    EdgeKind, OptimizationReport, POSE_GRAPH_CONVERGENCE_STEP_DEFAULT, POSE_GRAPH_DCS_ANNEAL_FACTOR_DEFAULT,
    POSE_GRAPH_DCS_PHI_DEFAULT, POSE_GRAPH_LM_INITIAL_DAMPING_DEFAULT, POSE_GRAPH_MAX_ITERATIONS_DEFAULT,
    PoseEdge, PoseGraph, PoseGraphConfig, PoseGraphError,
};
pub use pose_uncertainty::PoseUncertainty;
pub use robust_kernel::{ROBUST_KERNEL_GATE_FRACTION, WEAK_DIRECTION_INFORMATION};
pub use scan_points::ScanPoints;
pub use slam_stats::{DurationSummary, FailureCounts, SlamStats};

use crate::geometry::{Pose2, normalize_angle_rad};
use crate::grid::GridGeometry;
use crate::message::{Odometry, Scan, Tick};
use std::sync::Arc;
use std::time::Instant;

/// A scan whose registration found too few correspondences is new ground, mapped at the
/// odometry prediction, when fewer than this fraction of its points lie within the correspondence
/// lookup radius (0.5 m) of any stored point: most of what it sees is not in the map at all.
pub const NOVEL_SCAN_MAX_OVERLAP: f64 = 0.2;

/// ... at once while the map holds fewer than this many times `min_correspondences` points ...
pub const NOVEL_MAP_MAX_CORRESPONDENCES: usize = 2;
/// ... and on a larger map once this many consecutive scans were such (half a second at 10 Hz:
/// the robot has come out of a place where the laser saw next to nothing, such as a hall wider
/// than its range, into ground the map has never seen, and would otherwise dead-reckon until it
/// returns to mapped ground; one bad scan is still refused).
pub const NOVEL_SCAN_STREAK: u32 = 5;
/// A new-ground scan is mapped at its own registration, not at the prediction, when that
/// registration converged with at least this many inliers and passed every other quality test
/// (residual, correction, agreement with odometry). At a start in a room wider than the laser's
/// range the map is a few far returns while the robot turns in place; the scan that first maps
/// the walls matched 6–9 of them, and its registration was 0.2° nearer the true heading than the
/// odometry, which a heading error that every later scan inherits makes 0.9 m of ATE. Over 13
/// maps × 2 seeds (closest-rr) it changed one trial, `ipa_office_g` seed 1: ATE 0.879 → 0.075 m,
/// coverage 0.926 → 0.998; the 25 others kept their trajectory bit for bit.
pub const NOVEL_REGISTERED_MIN_INLIERS: u32 = 6;

/// A registration that disagrees with the odometry prediction is accepted after all (a
/// relocalization) when this many consecutive ticks' registrations found the same correction of
/// the prediction (half a second at 10 Hz; see `Slam::disagreement_persists`) ...
pub const RELOCALIZE_STREAK: u32 = 5;
/// ... the same within this much from one tick to the next (twice the 1.5 cm inlier RMS; a
/// 2° heading error moves the correction by under 2 mm per tick at 0.5 m/s) ...
pub const RELOCALIZE_AGREEMENT_M: f64 = 0.03;
/// ... and this much in heading (above the 0.1–0.3° scatter of successive registrations of one
/// place).
pub const RELOCALIZE_AGREEMENT_DEG: f64 = 0.5;

/// Whether two successive corrections of the prediction (map frame, position and heading) agree.
fn corrections_agree(a: Pose2, b: Pose2) -> bool {
    (a.x_m - b.x_m).hypot(a.y_m - b.y_m) <= RELOCALIZE_AGREEMENT_M
        && normalize_angle_rad(a.theta_rad - b.theta_rad).abs() <= RELOCALIZE_AGREEMENT_DEG.to_radians()
}

/// The outcome of one tick's registration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Registration {
    /// The registered pose; the scan may be added to the map.
    Accepted(Pose2),
    /// The odometry prediction, used because the scan was unusable or failed the quality test;
    /// the scan must not be added to the map.
    Rejected(Pose2),
    /// The odometry prediction for a scan without a single return (every beam `+inf`, as in a
    /// hall wider than the laser's range): nothing to register, but the scan says the space
    /// around is free up to the range maximum, so the grid takes it at the prediction (the
    /// point cloud gets nothing).
    NoReturns(Pose2),
}

/// Why a registration failed its quality test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RegistrationFailure {
    TooFewCorrespondences,
    ResidualTooLarge,
    CorrectionTooLarge,
    NotConverged,
    /// The registered pose disagrees with the odometry prediction beyond the odometry's noise
    /// model (a wrong minimum: aliased structure, a shifted map).
    OdometryDisagreement,
}

/// The SLAM state: the point-cloud map, the current estimate and the counters.
pub struct Slam {
    config: SlamConfig,
    beam_count: usize,
    map: PointMap,
    /// The last estimate and the odometry pose it belongs to.
    last: Option<(Pose2, Pose2)>,
    /// The covariance of the last estimate relative to the map.
    uncertainty: PoseUncertainty,
    stats: SlamStats,
    registration_ms: Vec<f64>,
    back_end: BackEnd,
    /// Insertions of earlier ticks moved by the last step's loop closure (ascending ticks).
    rebase: Vec<(Tick, Pose2)>,
    /// The odometry's systematic error, learnt from the registered motion.
    calibration: OdometryCalibration,
    /// Consecutive scans that saw mostly unmapped ground and matched too little of the map.
    novel_streak: u32,
    /// Consecutive registrations refused for disagreeing with the odometry that found the same
    /// correction of the prediction, and the last of those corrections.
    disagreement: Option<(u32, Pose2)>,
    /// Travel since the last registered scan.
    dead_reckoned_m: f64,
    /// The building's wall directions, once established (see [`HeadingReference`]).
    heading_reference: HeadingReference,
    /// The odometry until the first return (see [`FirstRegistration`]).
    blind_start: first_registration::BlindStart,
}

impl Slam {
    /// SLAM for scans of `beam_count` beams over a map covering `geometry`.
    pub fn new(config: SlamConfig, beam_count: usize, geometry: GridGeometry) -> Self {
        Self {
            map: PointMap::new(geometry, config.min_point_distance_m, config.correspondence_start_m)
                .with_normal_radius(config.normal_radius_m)
                .with_anchor_averaging(config.anchor_averaging_gate_m),
            config,
            beam_count,
            last: None,
            uncertainty: PoseUncertainty::at_floor(&config),
            stats: SlamStats::default(),
            registration_ms: Vec::new(),
            back_end: BackEnd::new(config.loop_closure, config),
            rebase: Vec::new(),
            calibration: OdometryCalibration::new(),
            novel_streak: 0,
            disagreement: None,
            dead_reckoned_m: 0.0,
            heading_reference: HeadingReference::new(),
            blind_start: Default::default(),
        }
    }

    pub fn map(&self) -> &PointMap {
        &self.map
    }

    /// The covariance of the current estimate relative to the map.
    pub fn uncertainty(&self) -> &PoseUncertainty {
        &self.uncertainty
    }

    pub fn registration_failures(&self) -> u64 {
        self.stats.registration_failures
    }

    pub fn stats(&self) -> SlamStats {
        SlamStats {
            map_points: self.map.len() as u64,
            registration_time_ms: DurationSummary::of(&self.registration_ms),
            loop_closure: self.back_end.stats(),
            optimized_trajectory: self.back_end.trajectory(),
            odometry_correction: self.calibration.correction(),
            heading_reference: HeadingReferenceStats {
                reference_deg: self.heading_reference.reference_rad().map(f64::to_degrees),
                ..self.stats.heading_reference
            },
            ..self.stats.clone()
        }
    }

    /// The insertions of earlier ticks that the last [`Self::step`] moved to corrected poses
    /// (after a loop closure; empty otherwise), in ascending tick order.
    pub fn take_rebase(&mut self) -> Vec<(Tick, Pose2)> {
        std::mem::take(&mut self.rebase)
    }

    /// The estimate for `scan`'s tick. The first tick's odometry pose defines the map frame.
    pub fn step(&mut self, scan: &Scan, odometry: &Odometry) -> Registration {
        self.step_shared(&Arc::new(scan.clone()), odometry)
    }

    /// [`Self::step`] with a scan that is also kept elsewhere (the map's insertion history): the
    /// back end's keyframes keep it too, not a copy of its points.
    pub fn step_shared(&mut self, scan: &Arc<Scan>, odometry: &Odometry) -> Registration {
        let fed = self.calibration.window_ticks();
        let travelled_m = self.last.map_or(0.0, |(_, last_odom)| {
            let u = last_odom.between(odometry.pose_in_odom);
            if u.is_finite() { u.x_m.hypot(u.y_m) } else { 0.0 }
        });
        let registered_before = self.registered_scans();
        let r = self.estimate(scan, odometry);
        if self.registered_scans() > registered_before {
            self.dead_reckoned_m = 0.0;
        } else {
            self.dead_reckoned_m += travelled_m;
            self.stats.longest_dead_reckoning_m =
                self.stats.longest_dead_reckoning_m.max(self.dead_reckoned_m);
        }
        // Only an accepted registration continues the calibration's window (see
        // `OdometryCalibration::on_registered`); anything else breaks it.
        if self.calibration.window_ticks() == fed {
            self.calibration.interrupt();
        }
        r
    }

    /// The scan of `tick` anchors the map (see [`FirstRegistration`]), if none did before.
    fn anchored(&mut self, tick: Tick) {
        self.stats.first_registration.get_or_insert(self.blind_start.at(tick));
    }

    /// Scans whose pose came from a registration that passed the quality test.
    fn registered_scans(&self) -> u64 {
        self.stats.registrations - self.stats.registration_failures - self.stats.novel_scans
    }

    fn estimate(&mut self, scan: &Arc<Scan>, odometry: &Odometry) -> Registration {
        // A streak of disagreements counts consecutive registrations only.
        let disagreement = self.disagreement.take();
        let odom = odometry.pose_in_odom;
        let Some(prediction) = self.predict(odom) else {
            self.stats.skipped_scans += 1;
            return Registration::Rejected(self.last.map_or(Pose2::default(), |(p, _)| p));
        };
        let predicted = match self.last {
            Some((pose, last_odom)) => {
                let increment = self.increment(last_odom, odom);
                if self.stats.first_registration.is_none() {
                    self.blind_start.add(pose, increment, &self.config.odometry_model);
                }
                self.uncertainty.predict(pose, increment, &self.config.odometry_model)
            }
            None => self.uncertainty,
        };
        self.uncertainty = predicted;
        self.last = Some((prediction, odom));
        if scan.ranges_m.len() != self.beam_count || !scan.has_usable_header() {
            self.stats.skipped_scans += 1;
            return Registration::Rejected(prediction);
        }
        let points = ScanPoints::from_scan(scan);
        self.stats.invalid_readings += points.invalid_readings;
        if points.is_empty() {
            self.stats.skipped_scans += 1;
            if scan.ranges_m.contains(&f32::INFINITY) {
                self.stats.no_return_scans += 1;
                return Registration::NoReturns(prediction);
            }
            return Registration::Rejected(prediction);
        }
        // The registration's time includes finding the scan's straight segments.
        let t0 = Instant::now();
        let segments = if self.config.heading_reference_weight > 0.0 && self.heading_reference.is_active() {
            scan_segments(&points.points_in_robot, self.config.range_noise_sigma_m)
        } else {
            Vec::new()
        };
        if self.map.is_empty() {
            if points.len() >= self.config.min_correspondences as usize {
                self.anchored(scan.tick);
            }
            self.heading_reference.observe(&segments, prediction.theta_rad);
            self.insert(&points, prediction);
            return Registration::Accepted(self.after_insertion(scan, prediction, odom));
        }
        let mut prior = self.prior(prediction, &predicted);
        if let Some(p) = prior.as_mut() {
            p.heading = self.heading_reference.prior(&segments, prediction.theta_rad).map(|h| HeadingPrior {
                information: h.information * self.config.heading_reference_weight,
                ..h
            });
            if p.heading.is_some() {
                self.stats.heading_reference.registrations_with_prior += 1;
            }
        }
        let mut outcome = register_with_prior(&points, &self.map, prediction, prior.as_ref(), &self.config);
        self.registration_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        self.stats.registrations += 1;
        self.stats.icp_iterations += u64::from(outcome.iterations);
        let verdict = self.check(&outcome, prediction).and_then(|()| {
            let chi2 = predicted.mahalanobis_sq(outcome.pose_in_map, prediction);
            // NaN (a singular covariance) disagrees too.
            if prior.is_some() && (chi2.is_nan() || chi2 > self.config.max_odometry_disagreement_chi2) {
                Err(RegistrationFailure::OdometryDisagreement)
            } else {
                Ok(())
            }
        });
        let verdict = match verdict {
            Err(RegistrationFailure::OdometryDisagreement)
                if self.disagreement_persists(disagreement, &outcome, prediction) =>
            {
                // The prior pulled the registration towards the wrong prediction: register again
                // from where it ended, without the prior.
                let again = register_with_prior(&points, &self.map, outcome.pose_in_map, None, &self.config);
                if self.check(&again, outcome.pose_in_map).is_ok() {
                    outcome = again;
                }
                self.stats.relocalizations += 1;
                Ok(())
            }
            other => other,
        };
        let strict = verdict.is_ok();
        let new_ground = verdict == Err(RegistrationFailure::TooFewCorrespondences)
            && self.is_new_ground(&points, prediction);
        let verdict = match verdict {
            // Few returns matched (a place wider than the laser's range, a start in an open
            // hall), but what matched agrees with the odometry and passed every other test: it is
            // the only evidence of the heading besides the odometry, whose turning error would
            // otherwise go into the map for good (`ipa_office_g` seed 4 dead-reckoned 10 m at
            // its start and kept the 2.4° it turned meanwhile). With the odometry prior in the
            // solve, what the few points leave open follows the odometry.
            Err(RegistrationFailure::TooFewCorrespondences)
                if !new_ground && self.sound_but_sparse(&outcome, prediction, &predicted) =>
            {
                Ok(())
            }
            other => other,
        };
        match verdict {
            Ok(()) => {
                if strict {
                    self.anchored(scan.tick);
                }
                let pose = outcome.pose_in_map;
                let degenerate = information_per_inlier_min(&outcome)
                    .is_some_and(|i| i < self.config.degenerate_information);
                if degenerate {
                    self.stats.degenerate_registrations += 1;
                }
                let along = observes_translation_along(&outcome.scan_information, pose.theta_rad);
                self.calibration.on_registered(pose, odom, !degenerate || along);
                self.heading_reference.observe(&segments, pose.theta_rad);
                self.novel_streak = 0;
                if let Some(prior) = &prior {
                    // The heading reference's term is left out: it is a pull towards a fixed
                    // direction, not evidence about the pose relative to the map, and counting it
                    // would tighten the next prior by what the reference itself says.
                    let information = outcome.scan_information * prior.scan_weight + prior.information;
                    self.uncertainty = predicted.update(&information, &self.config);
                }
                self.last = Some((pose, odom));
                self.insert(&points, pose);
                Registration::Accepted(self.after_insertion(scan, pose, odom))
            }
            Err(RegistrationFailure::TooFewCorrespondences) if new_ground => {
                // The map is still a handful of points (the first returns were few, as at a start
                // in a hall wider than the laser's range) and the scan sees mostly what is not in
                // it: nothing to register against, so map it at the odometry prediction. Without
                // this such a map would never grow. Once the map holds a couple of scans' worth,
                // a scan that matches nothing is a bad scan and is refused as before, unless
                // scans like it keep coming (see [`NOVEL_SCAN_STREAK`]).
                self.novel_streak = 0;
                self.stats.novel_scans += 1;
                // Mapped where its own registration put it if that registration is good in
                // every respect but the number of inliers: what it matched is the only evidence
                // of the heading besides odometry (see [`NOVEL_REGISTERED_MIN_INLIERS`]).
                let registered = self.sound_but_sparse(&outcome, prediction, &predicted);
                let at = if registered { outcome.pose_in_map } else { prediction };
                if registered {
                    self.last = Some((at, odom));
                }
                self.insert(&points, at);
                Registration::Accepted(self.after_insertion(scan, at, odom))
            }
            Err(reason) => {
                if reason != RegistrationFailure::TooFewCorrespondences {
                    self.novel_streak = 0;
                }
                self.stats.registration_failures += 1;
                let f = &mut self.stats.failures;
                match reason {
                    RegistrationFailure::TooFewCorrespondences => f.too_few_correspondences += 1,
                    RegistrationFailure::ResidualTooLarge => f.residual_too_large += 1,
                    RegistrationFailure::CorrectionTooLarge => f.correction_too_large += 1,
                    RegistrationFailure::NotConverged => f.not_converged += 1,
                    RegistrationFailure::OdometryDisagreement => f.odometry_disagreement += 1,
                }
                Registration::Rejected(prediction)
            }
        }
    }

    /// Whether a registration that disagrees with the odometry prediction (and passed every other
    /// test) is the latest of [`RELOCALIZE_STREAK`] in a row that all found the same correction
    /// of the prediction: then the prediction is what is wrong (an earlier weak registration or
    /// a slip of the wheels put the estimate off, and every tick since has been refused against
    /// it), not the scans, and the registration is accepted (a relocalization). A wrong minimum
    /// (aliased structure) moves with the robot and breaks the streak. Counts the streak.
    fn disagreement_persists(
        &mut self,
        before: Option<(u32, Pose2)>,
        outcome: &IcpOutcome,
        prediction: Pose2,
    ) -> bool {
        let correction = Pose2::new(
            outcome.pose_in_map.x_m - prediction.x_m,
            outcome.pose_in_map.y_m - prediction.y_m,
            normalize_angle_rad(outcome.pose_in_map.theta_rad - prediction.theta_rad),
        );
        let constrained =
            information_per_inlier_min(outcome).is_some_and(|i| i >= self.config.degenerate_information);
        let streak = match before {
            Some((n, last)) if constrained && corrections_agree(last, correction) => n + 1,
            _ if constrained => 1,
            _ => 0,
        };
        if streak >= RELOCALIZE_STREAK {
            return true;
        }
        self.disagreement = (streak > 0).then_some((streak, correction));
        false
    }

    /// Whether a scan that matched too few stored points is new ground to map at `prediction`
    /// (see [`NOVEL_SCAN_MAX_OVERLAP`]); counts the streak of such scans.
    fn is_new_ground(&mut self, points: &ScanPoints, prediction: Pose2) -> bool {
        let min = self.config.min_correspondences as usize;
        if points.len() < min || self.overlap_fraction(points, prediction) >= NOVEL_SCAN_MAX_OVERLAP {
            self.novel_streak = 0;
            return false;
        }
        self.novel_streak += 1;
        self.map.len() < NOVEL_MAP_MAX_CORRESPONDENCES * min || self.novel_streak >= NOVEL_SCAN_STREAK
    }

    /// The fraction of the scan's points at `pose` with a stored point within the lookup radius.
    fn overlap_fraction(&self, points: &ScanPoints, pose: Pose2) -> f64 {
        let near = points
            .points_in_robot
            .iter()
            .filter(|p| self.map.nearest_to(pose.transform_point(**p)).is_some())
            .count();
        near as f64 / points.len().max(1) as f64
    }

    /// Hands the insertion to the back end. After a loop closure that moved poses, rebuilds the
    /// point cloud from the keyframes at their corrected poses, keeps the moves of earlier ticks
    /// for [`Self::take_rebase`] and returns this tick's corrected pose (else `pose`).
    fn after_insertion(&mut self, scan: &Arc<Scan>, pose: Pose2, odom: Pose2) -> Pose2 {
        let tick = scan.tick;
        let Some(correction) = self.back_end.on_insertion(tick, pose, scan) else {
            return pose;
        };
        self.calibration.interrupt();
        // Rebuilt in place: a second map beside the first would double its memory for the rebuild.
        self.map.clear();
        for (kf_pose, kf_points) in self.back_end.keyframe_scans() {
            for p in &kf_points {
                self.map.insert_seen_from(kf_pose.transform_point(*p), kf_pose.position());
            }
        }
        self.rebase = correction.moved.into_iter().filter(|(t, _)| *t < tick).collect();
        let current = correction.current_pose_in_map;
        self.last = Some((current, odom));
        current
    }

    /// The odometry prior of this tick's registration, if configured.
    fn prior(&self, prediction: Pose2, predicted: &PoseUncertainty) -> Option<PosePrior> {
        if !self.config.odometry_prior {
            return None;
        }
        Some(PosePrior {
            pose_in_map: prediction,
            information: predicted.information()?,
            scan_weight: 1.0 / (self.config.scan_sigma_m * self.config.scan_sigma_m),
            heading: None,
        })
    }

    fn predict(&self, odom: Pose2) -> Option<Pose2> {
        if !odom.is_finite() {
            return None;
        }
        let p = match self.last {
            None => odom,
            Some((pose, last_odom)) => pose.compose(self.increment(last_odom, odom)),
        };
        p.is_finite().then_some(p)
    }

    /// The odometry increment from `last_odom` to `odom` (robot frame), corrected by the
    /// calibration when it is on.
    fn increment(&self, last_odom: Pose2, odom: Pose2) -> Pose2 {
        let measured = last_odom.between(odom);
        if self.config.odometry_calibration { self.calibration.corrected(measured) } else { measured }
    }

    /// The odometry's systematic error as estimated so far.
    pub fn odometry_correction(&self) -> OdometryCorrection {
        self.calibration.correction()
    }

    /// The quality test of section "Robust behaviour" (issue 4).
    pub fn check(&self, o: &IcpOutcome, prediction: Pose2) -> Result<(), RegistrationFailure> {
        let c = &self.config;
        let moved_m = o.pose_in_map.position().distance_m(prediction.position());
        let turned_rad = normalize_angle_rad(o.pose_in_map.theta_rad - prediction.theta_rad).abs();
        if o.inliers < c.min_correspondences {
            Err(RegistrationFailure::TooFewCorrespondences)
        } else if !o.converged {
            Err(RegistrationFailure::NotConverged)
        } else if o.rmse_m.is_nan() || o.rmse_m > c.max_rmse_m {
            Err(RegistrationFailure::ResidualTooLarge)
        } else if moved_m.is_nan() || moved_m > c.max_correction_m || turned_rad > c.max_correction_rad {
            Err(RegistrationFailure::CorrectionTooLarge)
        } else {
            Ok(())
        }
    }

    /// Whether a registration with fewer inliers than the quality test asks for is good in every
    /// other respect: converged with at least [`NOVEL_REGISTERED_MIN_INLIERS`], its residual and
    /// correction within the limits, and within the odometry's noise of `prediction`.
    fn sound_but_sparse(&self, o: &IcpOutcome, prediction: Pose2, predicted: &PoseUncertainty) -> bool {
        o.converged
            && o.inliers >= NOVEL_REGISTERED_MIN_INLIERS
            && o.rmse_m <= self.config.max_rmse_m
            && self.within_correction_limits(o, prediction)
            && predicted.mahalanobis_sq(o.pose_in_map, prediction)
                <= self.config.max_odometry_disagreement_chi2
    }

    /// Whether a registration corrects the prediction by no more than the quality test allows.
    fn within_correction_limits(&self, o: &IcpOutcome, prediction: Pose2) -> bool {
        let moved_m = o.pose_in_map.position().distance_m(prediction.position());
        let turned_rad = normalize_angle_rad(o.pose_in_map.theta_rad - prediction.theta_rad).abs();
        moved_m <= self.config.max_correction_m && turned_rad <= self.config.max_correction_rad
    }

    fn insert(&mut self, points: &ScanPoints, pose: Pose2) {
        for p in &points.points_in_robot {
            self.map.insert_seen_from(pose.transform_point(*p), pose.position());
        }
    }
}

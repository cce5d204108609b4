//! [`PointMap::with_anchor_averaging`]: later returns move a line's anchor along its normal to
//! the mean of its returns, only from the face it was seen on and within the gate.

use super::{PointMap, Surface};
use crate::geometry::WorldPoint;
use crate::grid::GridGeometry;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const GATE_M: f64 = 0.03;

fn map(gate_m: f64) -> PointMap {
    PointMap::new(GridGeometry::new(WorldPoint::new(0.0, 0.0), 0.05, 100, 100), 0.05, 0.5)
        .with_normal_radius(0.15)
        .with_anchor_averaging(gate_m)
}

/// A wall along x = 2 m, its points `spacing_m` apart from y = 1 m, seen from x = 0.
fn wall(m: &mut PointMap, spacing_m: f64, points: usize) {
    for i in 0..points {
        let y = 1.0 + spacing_m * i as f64;
        assert!(m.insert_seen_from(WorldPoint::new(2.0, y), WorldPoint::new(0.0, y)));
    }
}

fn anchor(m: &PointMap, index: u32) -> WorldPoint {
    match m.surface(index) {
        Surface::Line(_, anchor) => anchor,
        other => panic!("point {index} is not on a line: {other:?}"),
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn a_return_moves_the_anchor_to_the_mean_of_the_fit_and_the_returns() {
    let mut m = map(GATE_M);
    wall(&mut m, 0.06, 20);
    // Point 10 sits at y = 1.6; its last fit (when point 12 arrived) took the five points within
    // 15 cm, y = 1.48 ..= 1.72, centroid (2.0, 1.6): that fit counts five times.
    let a = anchor(&m, 10);
    assert!(close(a.x_m, 2.0) && close(a.y_m, 1.6), "{a:?}");
    let sensor = WorldPoint::new(0.0, 1.6);
    // 1.2 cm behind the wall (within the 3 cm gate): the mean offset is 0.012 / 6.
    assert!(!m.insert_seen_from(WorldPoint::new(2.012, 1.61), sensor), "within the minimum distance");
    let a = anchor(&m, 10);
    assert!(close(a.x_m, 2.0 + 0.012 / 6.0) && close(a.y_m, 1.6), "{a:?}");
    // From the wall's other face, and 4 cm off (beyond the gate): nothing moves.
    m.insert_seen_from(WorldPoint::new(2.012, 1.6), WorldPoint::new(4.0, 1.6));
    m.insert_seen_from(WorldPoint::new(2.04, 1.6), sensor);
    m.insert(WorldPoint::new(2.01, 1.6)); // no sensor: no side
    let b = anchor(&m, 10);
    assert_eq!((b.x_m.to_bits(), b.y_m.to_bits()), (a.x_m.to_bits(), a.y_m.to_bits()));
    // A second return 6 mm in front: (0.012 − 0.006) / 7.
    m.insert_seen_from(WorldPoint::new(1.994, 1.59), sensor);
    let a = anchor(&m, 10);
    assert!(close(a.x_m, 2.0 + 0.006 / 7.0), "{a:?}");
    // Its neighbour's anchor was not the nearest point to either return and stays.
    let n = anchor(&m, 12);
    assert!(close(n.x_m, 2.0) && close(n.y_m, 1.72), "{n:?}");
}

#[test]
fn a_refit_starts_the_mean_again_and_no_gate_means_no_averaging() {
    let mut m = map(GATE_M);
    wall(&mut m, 0.12, 12);
    // Point 5 at y = 1.6, fitted from y = 1.48, 1.6, 1.72.
    m.insert_seen_from(WorldPoint::new(2.015, 1.6), WorldPoint::new(0.0, 1.6));
    assert!(close(anchor(&m, 5).x_m, 2.0 + 0.015 / 4.0));
    // A new point 6 cm from both neighbours refits point 5 from four points: the returns
    // averaged before are gone with the old fit.
    assert!(m.insert_seen_from(WorldPoint::new(2.0, 1.66), WorldPoint::new(0.0, 1.66)));
    let a = anchor(&m, 5);
    assert!(close(a.x_m, 2.0) && close(a.y_m, (1.48 + 1.6 + 1.66 + 1.72) / 4.0), "{a:?}");
    // The next return counts against the new fit only: 0.008 / (4 + 1).
    m.insert_seen_from(WorldPoint::new(2.008, 1.6), WorldPoint::new(0.0, 1.6));
    assert!(close(anchor(&m, 5).x_m, 2.0 + 0.008 / 5.0), "{:?}", anchor(&m, 5));

    for gate_m in [0.0, -1.0, f64::NAN] {
        let mut m = map(gate_m);
        wall(&mut m, 0.06, 20);
        m.insert_seen_from(WorldPoint::new(2.012, 1.61), WorldPoint::new(0.0, 1.6));
        let a = anchor(&m, 10);
        assert!(close(a.x_m, 2.0), "gate {gate_m}: {a:?}");
    }
}

/// The reason for it: with 1 cm of range noise, a wall's anchors fitted from its first scan lie
/// a few millimetres off the wall; averaged over the scans that follow they lie far closer.
#[test]
fn averaged_anchors_lie_closer_to_the_wall_than_first_fits() {
    let mean_offset_m = |gate_m: f64| {
        let mut m = map(gate_m);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, 0.01).unwrap();
        for scan in 0..40 {
            let sensor = WorldPoint::new(0.0, 2.0 + 0.02 * scan as f64);
            // Returns every 2 cm along the wall, shifted by the scan so they fall anywhere.
            for i in 0..100 {
                let y = 1.0 + 0.02 * i as f64 + 0.0005 * scan as f64;
                m.insert_seen_from(WorldPoint::new(2.0 + noise.sample(&mut rng), y), sensor);
            }
        }
        let offsets: Vec<f64> = (0..m.len() as u32)
            .filter(|&j| (1.3..2.7).contains(&m.point(j).y_m))
            .filter_map(|j| match m.surface(j) {
                Surface::Line(_, a) => Some((a.x_m - 2.0).abs()),
                _ => None,
            })
            .collect();
        assert!(offsets.len() > 20, "{}", offsets.len());
        offsets.iter().sum::<f64>() / offsets.len() as f64
    };
    let (first_fits, averaged) = (mean_offset_m(0.0), mean_offset_m(GATE_M));
    // Measured: 2.1 mm from the first fits, 1.1 mm averaged (each anchor takes the returns it
    // is the nearest stored point to, a few per scan).
    assert!(first_fits > 0.0015, "{first_fits}");
    assert!(averaged < 0.6 * first_fits, "averaged {averaged} against first fits {first_fits}");
}

//! [`ScanPoints`]: a scan's returns as points in the robot frame, the input of ICP, with its invalid
//! readings counted.

use crate::geometry::WorldPoint;
use crate::message::Scan;

/// One scan's returns as points in the robot frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScanPoints {
    pub points_in_robot: Vec<WorldPoint>,
    /// Readings that were neither a return nor REP 117's `+inf` "no return": NaN, `-inf`,
    /// negative, or finite beyond the range maximum.
    pub invalid_readings: u64,
}

impl ScanPoints {
    pub fn from_scan(scan: &Scan) -> Self {
        let range_max_m = f64::from(scan.range_max_m);
        let mut out = ScanPoints::default();
        for (i, &r) in scan.ranges_m.iter().enumerate() {
            let r = f64::from(r);
            if r.is_finite() && r >= 0.0 && r <= range_max_m {
                let a = scan.beam_angle_rad(i);
                out.points_in_robot.push(WorldPoint::new(r * a.cos(), r * a.sin()));
            } else if r != f64::INFINITY {
                out.invalid_readings += 1;
            }
        }
        out
    }

    pub fn len(&self) -> usize {
        self.points_in_robot.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points_in_robot.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan(ranges_m: Vec<f32>) -> Scan {
        let n = ranges_m.len();
        Scan {
            tick: 0,
            angle_min_rad: -std::f64::consts::FRAC_PI_2,
            angle_increment_rad: std::f64::consts::PI / (n - 1) as f64,
            range_max_m: 8.0,
            ranges_m,
        }
    }

    #[test]
    fn invalid_readings_are_counted_and_no_returns_are_not() {
        let s = scan(vec![1.0, f32::NAN, f32::INFINITY, -1.0, 9.0, f32::NEG_INFINITY, 2.0]);
        let p = ScanPoints::from_scan(&s);
        assert_eq!(p.len(), 2);
        assert_eq!(p.invalid_readings, 4);
    }
}

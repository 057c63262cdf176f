//! Threshold grids built exactly as numpy builds them (spec §4.3).
//!
//! A range `(start, stop, step)` has `N = ceil((stop − start)/step)` thresholds
//! `x_k = start + k·δ + step/2` with `δ = (start + step) − start` in f64: `np.arange(a, b, h) + h/2`.

/// A half-open `(start, stop, step)` range, as passed to `np.arange`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// First edge.
    pub start: f64,
    /// End edge (exclusive).
    pub stop: f64,
    /// Step.
    pub step: f64,
}

impl Range {
    /// A range.
    pub const fn new(start: f64, stop: f64, step: f64) -> Self {
        Range { start, stop, step }
    }

    /// The midpoint thresholds `np.arange(start, stop, step) + step/2`.
    pub fn midpoints(&self) -> Vec<f64> {
        let n = ((self.stop - self.start) / self.step).ceil().max(0.0) as usize;
        let delta = (self.start + self.step) - self.start;
        (0..n).map(|k| self.start + k as f64 * delta + self.step / 2.0).collect()
    }

    /// The weight of one threshold in the normalised sum, `step / (stop − start)`.
    pub fn weight(&self) -> f64 {
        self.step / (self.stop - self.start)
    }
}

/// IoU accuracy thresholds (strict `iou > τ`).
pub const IOU_THRESHOLDS: [f64; 3] = [0.25, 0.50, 0.75];
/// Pose accuracy thresholds `(deg, cm)` (strict `deg < d and cm < c`).
pub const POSE_THRESHOLDS_DEG_CM: [(f64, f64); 4] = [(5.0, 2.0), (5.0, 5.0), (10.0, 2.0), (10.0, 5.0)];
/// AUC@25, AUC@50, AUC@75 ranges over IoU.
pub const IOU_AUC_RANGES: [Range; 3] =
    [Range::new(0.25, 1.0, 0.075), Range::new(0.5, 1.0, 0.005), Range::new(0.75, 1.0, 0.0025)];
/// VUS ranges `(deg, cm)`: 5°2cm, 5°5cm, 10°2cm, 10°5cm.
pub const VUS_RANGES_DEG_CM: [(Range, Range); 4] = [
    (Range::new(0.0, 5.0, 0.05), Range::new(0.0, 2.0, 0.02)),
    (Range::new(0.0, 5.0, 0.05), Range::new(0.0, 5.0, 0.05)),
    (Range::new(0.0, 10.0, 0.1), Range::new(0.0, 2.0, 0.02)),
    (Range::new(0.0, 10.0, 0.1), Range::new(0.0, 5.0, 0.05)),
];
/// The rotation-error AUC range in degrees.
pub const DEG_AUC_RANGE: Range = Range::new(0.0, 5.0, 0.01);
/// The translation-error AUC range in centimetres.
pub const CM_AUC_RANGE: Range = Range::new(0.0, 10.0, 0.01);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_sizes_and_ends_of_spec_table() {
        let check = |r: Range, n: usize, first: f64, last: f64| {
            let m = r.midpoints();
            assert_eq!(m.len(), n, "{r:?}");
            assert!((m[0] - first).abs() < 1e-12 && (m[n - 1] - last).abs() < 1e-12, "{r:?}");
        };
        check(IOU_AUC_RANGES[0], 10, 0.2875, 0.9625);
        check(IOU_AUC_RANGES[1], 100, 0.5025, 0.9975);
        check(IOU_AUC_RANGES[2], 100, 0.75125, 0.99875);
        check(VUS_RANGES_DEG_CM[0].0, 100, 0.025, 4.975);
        check(VUS_RANGES_DEG_CM[0].1, 100, 0.01, 1.99);
        check(VUS_RANGES_DEG_CM[1].1, 100, 0.025, 4.975);
        check(DEG_AUC_RANGE, 500, 0.005, 4.995);
        check(CM_AUC_RANGE, 1000, 0.005, 9.995);
    }
}

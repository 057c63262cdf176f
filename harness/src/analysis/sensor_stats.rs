//! How faithful a depth model or segmenter is, measured against the perfect render: fill rate and
//! error of depth on object pixels by distance, by surface finish and at depth edges, and the mask
//! IoU of the segmenter against the visible ground truth (`posebench sensors`).

use posebench_core::Finish;
use posebench_render::segmenter::Masks;
use serde::Serialize;
use std::collections::BTreeMap;

/// Distance bins of object pixels, m (lower edges; the last is open).
pub const DISTANCE_BINS_M: [f64; 6] = [0.2, 0.4, 0.8, 1.2, 1.6, 2.0];

/// A reading whose relative error is over this is an outlier (a flying pixel, a wrong match).
pub const OUTLIER_REL: f64 = 0.05;

/// The range where fill-rate targets are stated (Intel's D400 figures: 0.4–2 m).
pub const TARGET_RANGE_M: [f64; 2] = [0.4, 2.0];

/// Luminance under which a matte surface counts as dark.
pub const DARK_LUMINANCE: f64 = 0.1;

/// Fill and error of a set of pixels.
#[derive(Clone, Debug, Default, Serialize)]
pub struct DepthCell {
    /// Pixels with true depth.
    pub pixels: u64,
    /// Of them, pixels the model gave a depth.
    pub valid: u64,
    /// Of the valid, outliers (relative error over [`OUTLIER_REL`]).
    pub outliers: u64,
    #[serde(skip)]
    sq_err_m2: f64,
    #[serde(skip)]
    sq_disp_px2: f64,
    #[serde(skip)]
    rel_errs: Vec<f32>,
    #[serde(skip)]
    disp_errs: Vec<f32>,
}

/// A finished [`DepthCell`].
#[derive(Clone, Debug, Serialize)]
pub struct DepthRow {
    /// Pixels with true depth.
    pub pixels: u64,
    /// Fraction of them with a reading.
    pub fill: f64,
    /// Fraction of the readings that are outliers.
    pub outlier_rate: f64,
    /// RMS error of the inlier readings, mm.
    pub rms_mm: f64,
    /// RMS error of the inliers as a disparity error, px (`Δz · f · B / z²`).
    pub rms_disparity_px: f64,
    /// Median relative error of all readings, %.
    pub median_rel_pct: f64,
    /// Robust σ of the disparity error of all readings (1.4826 · median absolute error), px: the
    /// figure comparable with a sensor's quoted sub-pixel RMS, which is measured on flat targets.
    pub robust_disparity_px: f64,
}

impl DepthCell {
    fn add(&mut self, truth: f64, reading: f64, fb: f64) {
        self.pixels += 1;
        if reading <= 0.0 {
            return;
        }
        self.valid += 1;
        let err = reading - truth;
        let rel = err.abs() / truth;
        self.rel_errs.push(rel as f32);
        self.disp_errs.push((err * fb / (truth * truth)).abs() as f32);
        if rel > OUTLIER_REL {
            self.outliers += 1;
        } else {
            self.sq_err_m2 += err * err;
            let dd = err * fb / (truth * truth);
            self.sq_disp_px2 += dd * dd;
        }
    }

    fn merge(&mut self, o: &DepthCell) {
        self.pixels += o.pixels;
        self.valid += o.valid;
        self.outliers += o.outliers;
        self.sq_err_m2 += o.sq_err_m2;
        self.sq_disp_px2 += o.sq_disp_px2;
        self.rel_errs.extend_from_slice(&o.rel_errs);
        self.disp_errs.extend_from_slice(&o.disp_errs);
    }

    /// The finished figures.
    pub fn row(&self) -> DepthRow {
        let inliers = (self.valid - self.outliers).max(1) as f64;
        let median = |v: &[f32]| {
            let mut e = v.to_vec();
            e.sort_by(f32::total_cmp);
            e.get(e.len() / 2).map_or(f64::NAN, |&x| f64::from(x))
        };
        DepthRow {
            pixels: self.pixels,
            fill: self.valid as f64 / self.pixels.max(1) as f64,
            outlier_rate: self.outliers as f64 / self.valid.max(1) as f64,
            rms_mm: (self.sq_err_m2 / inliers).sqrt() * 1e3,
            rms_disparity_px: (self.sq_disp_px2 / inliers).sqrt(),
            median_rel_pct: median(&self.rel_errs) * 100.0,
            robust_disparity_px: 1.4826 * median(&self.disp_errs),
        }
    }
}

/// Everything measured of one depth model.
#[derive(Clone, Debug, Default)]
pub struct DepthStats {
    /// Object pixels by distance bin.
    pub by_distance: Vec<DepthCell>,
    /// Object pixels in [`TARGET_RANGE_M`] by finish (dark matte apart): keys as [`surface_name`].
    pub by_surface: BTreeMap<&'static str, DepthCell>,
    /// Object pixels within 2 px of a depth jump over 4 %, in the target range.
    pub edges: DepthCell,
    /// Every pixel of the view with true depth (fixtures and walls too).
    pub all_pixels: DepthCell,
}

/// The surface class a pixel is reported under: its finish, with dark matte surfaces apart.
pub fn surface_name(finish: Finish, luminance: f64) -> &'static str {
    match finish {
        Finish::Matte if luminance < DARK_LUMINANCE => "dark matte",
        f => f.name(),
    }
}

/// One view's perfect data, for [`DepthStats::add_view`].
pub struct TruthView<'a> {
    /// Image width, px.
    pub width: usize,
    /// Rendered z-depth, m.
    pub depth_hxw_m: &'a [f32],
    /// Visible instance ids (0: not an object).
    pub instance_hxw: &'a [u32],
    /// Surface finish per pixel.
    pub finish_hxw: &'a [Finish],
    /// RGB8.
    pub rgb_hxwx3: &'a [u8],
    /// Focal length × baseline, px·m (to express errors as disparity).
    pub fb_px_m: f64,
}

impl DepthStats {
    /// Adds one view's readings.
    pub fn add_view(&mut self, truth: &TruthView, reading: &[f32]) {
        if self.by_distance.is_empty() {
            self.by_distance = vec![DepthCell::default(); DISTANCE_BINS_M.len()];
        }
        let w = truth.width;
        let h = truth.depth_hxw_m.len() / w.max(1);
        let d = truth.depth_hxw_m;
        for i in 0..d.len() {
            let z = f64::from(d[i]);
            if z <= 0.0 {
                continue;
            }
            let r = f64::from(reading[i]);
            self.all_pixels.add(z, r, truth.fb_px_m);
            if truth.instance_hxw[i] == 0 {
                continue;
            }
            if let Some(b) = DISTANCE_BINS_M.iter().rposition(|&lo| z >= lo) {
                self.by_distance[b].add(z, r, truth.fb_px_m);
            }
            if !(TARGET_RANGE_M[0]..=TARGET_RANGE_M[1]).contains(&z) {
                continue;
            }
            let lum = posebench_render::sensor::luminance(&truth.rgb_hxwx3[3 * i..3 * i + 3]);
            self.by_surface.entry(surface_name(truth.finish_hxw[i], lum)).or_default().add(
                z,
                r,
                truth.fb_px_m,
            );
            let (u, v) = (i % w, i / w);
            let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
            for y in v.saturating_sub(2)..(v + 3).min(h) {
                for x in u.saturating_sub(2)..(u + 3).min(w) {
                    let zz = d[y * w + x];
                    lo = lo.min(zz);
                    hi = hi.max(zz);
                }
            }
            if lo <= 0.0 || f64::from(hi - lo) > 0.04 * f64::from(lo) {
                self.edges.add(z, r, truth.fb_px_m);
            }
        }
    }

    /// Adds another run's figures (of the same model).
    pub fn merge(&mut self, o: &DepthStats) {
        if self.by_distance.is_empty() {
            self.by_distance = vec![DepthCell::default(); DISTANCE_BINS_M.len()];
        }
        for (a, b) in self.by_distance.iter_mut().zip(&o.by_distance) {
            a.merge(b);
        }
        for (k, c) in &o.by_surface {
            self.by_surface.entry(k).or_default().merge(c);
        }
        self.edges.merge(&o.edges);
        self.all_pixels.merge(&o.all_pixels);
    }
}

/// The segmenter against the visible ground truth.
#[derive(Clone, Debug, Default, Serialize)]
pub struct MaskStats {
    /// IoU of each ground-truth object (visible, ≥ 20 px) with the mask reported under its id
    /// (0 when it was missed or merged into another).
    pub ious: Vec<f64>,
    /// Objects by COCO size class (small < 32², medium, large > 96² visible px): [total, missed].
    pub by_size: [[u64; 2]; 3],
    /// Objects by visible fraction (< 0.3, 0.3–0.6, ≥ 0.6): [total, missed].
    pub by_visibility: [[u64; 2]; 3],
    /// Objects merged into another object's mask.
    pub merged: u64,
}

impl MaskStats {
    /// Adds one view.
    pub fn add_view(&mut self, instance_hxw: &[u32], visib_fract: &BTreeMap<u32, f64>, masks: &Masks) {
        let mut truth: BTreeMap<u32, u64> = BTreeMap::new();
        for &id in instance_hxw.iter().filter(|&&id| id != 0) {
            *truth.entry(id).or_default() += 1;
        }
        for (&id, &area) in truth.iter().filter(|(_, a)| **a >= 20) {
            let size = if area < 32 * 32 {
                0
            } else if area <= 96 * 96 {
                1
            } else {
                2
            };
            let vis = visib_fract.get(&id).copied().unwrap_or(1.0);
            let vis_bin = if vis < 0.3 {
                0
            } else if vis < 0.6 {
                1
            } else {
                2
            };
            self.by_size[size][0] += 1;
            self.by_visibility[vis_bin][0] += 1;
            match masks.get(&id) {
                Some(m) => {
                    let (mut inter, mut union) = (0u64, 0u64);
                    for (&t, &p) in instance_hxw.iter().zip(m) {
                        let t = t == id;
                        inter += u64::from(t && p);
                        union += u64::from(t || p);
                    }
                    self.ious.push(inter as f64 / union.max(1) as f64);
                }
                None => {
                    self.ious.push(0.0);
                    // Merged: most of its pixels lie in another object's mask.
                    let covered = masks.values().any(|m| {
                        let inside =
                            instance_hxw.iter().zip(m).filter(|(t, p)| **t == id && **p).count() as u64;
                        2 * inside > area
                    });
                    if covered {
                        self.merged += 1;
                    } else {
                        self.by_size[size][1] += 1;
                        self.by_visibility[vis_bin][1] += 1;
                    }
                }
            }
        }
    }

    /// Mean IoU over all objects, and over found objects only.
    pub fn mean_iou(&self) -> (f64, f64) {
        let n = self.ious.len().max(1) as f64;
        let found: Vec<f64> = self.ious.iter().copied().filter(|&x| x > 0.0).collect();
        (self.ious.iter().sum::<f64>() / n, found.iter().sum::<f64>() / found.len().max(1) as f64)
    }

    /// IoU quantiles (10, 25, 50, 75, 90 %) over all objects.
    pub fn quantiles(&self) -> [f64; 5] {
        let mut v = self.ious.clone();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| {
            v.get(((v.len().saturating_sub(1)) as f64 * p).round() as usize).copied().unwrap_or(f64::NAN)
        };
        [q(0.1), q(0.25), q(0.5), q(0.75), q(0.9)]
    }
}

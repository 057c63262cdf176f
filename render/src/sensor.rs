//! Depth-sensor models applied to the renderer's perfect z-depth.
//!
//! - [`DepthModel::Perfect`]: the rendered metric z-depth.
//! - [`DepthModel::Kinect`]: structured-light / ToF-style noise after Handa et al. 2014 (ICL-NUIM)
//!   and Nguyen et al. 2012: lateral jitter of the sampling position (σ 0.5 px), axial noise growing
//!   with depth (σ_z = 1.2 mm + 1.9 mm·(z − 0.4 m)²), disparity quantisation (1/8 px at a 7.5 cm
//!   baseline), dropout at depth edges and on dark surfaces, and a 0.3–4 m range.
//! - [`DepthModel::Stereo`]: active stereo as a D435 does it: a left/right IR pair is formed with a
//!   projected dot pattern (the projector at the left camera; the right image from the right camera's
//!   own render, with projector occlusion), then depth is recovered by block matching (SAD over a
//!   window, winner-take-all with a uniqueness test and equiangular sub-pixel refinement). Depth is missing where
//!   matching fails, as on a real sensor: occlusions, dark or untextured regions, far range.

use posebench_core::CameraIntrinsics;
use posebench_core::rng::Rng;

/// Kinect-style noise parameters. `Default` as documented on [`DepthModel::Kinect`].
#[derive(Clone, Debug, PartialEq)]
pub struct KinectParams {
    /// Lateral jitter of the sampling position, px. Default 0.5.
    pub lateral_sigma_px: f64,
    /// Baseline for disparity quantisation, m. Default 0.075.
    pub baseline_m: f64,
    /// Disparity quantisation step, px. Default 1/8.
    pub disparity_step_px: f64,
    /// Relative depth jump that makes a pixel an edge. Default 0.03 (3 % of depth).
    pub edge_jump_rel: f64,
    /// Dropout probability at edges. Default 0.7.
    pub edge_dropout: f64,
    /// Luminance (0–1) under which a surface counts as dark. Default 0.08.
    pub dark_luminance: f64,
    /// Dropout probability on dark surfaces. Default 0.6.
    pub dark_dropout: f64,
    /// Valid range, m. Default 0.3–4.
    pub range_m: [f64; 2],
}

impl Default for KinectParams {
    fn default() -> Self {
        KinectParams {
            lateral_sigma_px: 0.5,
            baseline_m: 0.075,
            disparity_step_px: 0.125,
            edge_jump_rel: 0.03,
            edge_dropout: 0.7,
            dark_luminance: 0.08,
            dark_dropout: 0.6,
            range_m: [0.3, 4.0],
        }
    }
}

/// Active-stereo parameters. `Default`: a D435-like 5 cm baseline, 7×7 SAD, 1 in 4 pixels lit by a dot.
#[derive(Clone, Debug, PartialEq)]
pub struct StereoParams {
    /// Baseline, m (the right camera sits at +x of the left). Default 0.05.
    pub baseline_m: f64,
    /// Half window of the SAD block, px (block = 2·h + 1). Default 3.
    pub half_window_px: usize,
    /// Largest disparity searched, px. Default 112 (≈ 0.27 m at 605 px focal length).
    pub max_disparity_px: usize,
    /// Fraction of projector pixels that carry a dot. Default 0.25.
    pub dot_density: f64,
    /// Ambient IR level relative to a dot. Default 0.15.
    pub ambient: f64,
    /// Image noise σ (relative to a dot). Default 0.02.
    pub noise_sigma: f64,
    /// Second-best cost must exceed the best by this factor. Default 1.15.
    pub uniqueness: f64,
    /// Valid range, m. Default 0.2–6.
    pub range_m: [f64; 2],
}

impl Default for StereoParams {
    fn default() -> Self {
        StereoParams {
            baseline_m: 0.05,
            half_window_px: 3,
            max_disparity_px: 112,
            dot_density: 0.25,
            ambient: 0.15,
            noise_sigma: 0.02,
            uniqueness: 1.15,
            range_m: [0.2, 6.0],
        }
    }
}

/// Which depth the predictor gets.
#[derive(Clone, Debug, PartialEq)]
pub enum DepthModel {
    /// Rendered z-depth.
    Perfect,
    /// Kinect-style noise.
    Kinect(KinectParams),
    /// Active stereo with block matching (needs the right camera's depth).
    Stereo(StereoParams),
}

/// Luminance in [0, 1] of an RGB8 pixel.
fn luminance(rgb: &[u8]) -> f64 {
    (0.2126 * f64::from(rgb[0]) + 0.7152 * f64::from(rgb[1]) + 0.0722 * f64::from(rgb[2])) / 255.0
}

/// Applies the Kinect model to a z-depth map (0 = no data), seeded.
pub fn kinect(
    depth_hxw_m: &[f32],
    rgb_hxwx3: &[u8],
    k: &CameraIntrinsics,
    p: &KinectParams,
    seed: u64,
) -> Vec<f32> {
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let mut rng = Rng::for_stage(seed, 0, "kinect");
    let at = |u: isize, v: isize| -> f64 {
        if u < 0 || v < 0 || u >= w as isize || v >= h as isize {
            0.0
        } else {
            f64::from(depth_hxw_m[v as usize * w + u as usize])
        }
    };
    let mut out = vec![0.0f32; w * h];
    for v in 0..h {
        for u in 0..w {
            let su = (u as f64 + p.lateral_sigma_px * rng.gauss()).round() as isize;
            let sv = (v as f64 + p.lateral_sigma_px * rng.gauss()).round() as isize;
            let z = at(su, sv);
            let edge_roll = rng.unit();
            let dark_roll = rng.unit();
            let noise = rng.gauss();
            if z <= 0.0 || z < p.range_m[0] || z > p.range_m[1] {
                continue;
            }
            let neighbours = [at(su - 1, sv), at(su + 1, sv), at(su, sv - 1), at(su, sv + 1)];
            let edge = neighbours.iter().any(|&n| n <= 0.0 || (n - z).abs() > p.edge_jump_rel * z);
            if edge && edge_roll < p.edge_dropout {
                continue;
            }
            let i = (sv as usize) * w + su as usize;
            if luminance(&rgb_hxwx3[3 * i..3 * i + 3]) < p.dark_luminance && dark_roll < p.dark_dropout {
                continue;
            }
            let sigma = 0.0012 + 0.0019 * (z - 0.4).powi(2);
            let z_noisy = (z + sigma * noise).max(1e-3);
            let bf = p.baseline_m * k.fx_px;
            let d = (bf / z_noisy / p.disparity_step_px).round() * p.disparity_step_px;
            if d > 0.0 {
                out[v * w + u] = (bf / d) as f32;
            }
        }
    }
    out
}

/// The dot pattern of the projector (at the left camera, same pixel grid), seeded: random dots
/// blurred by a 3×3 binomial kernel, as a projector's dots are not single sharp pixels.
fn dot_pattern(w: usize, h: usize, density: f64, seed: u64) -> Vec<f32> {
    let mut rng = Rng::for_stage(seed, 1, "dots");
    let raw: Vec<f32> = (0..w * h).map(|_| if rng.unit() < density { 1.0 } else { 0.0 }).collect();
    let kernel = [1.0f32, 2.0, 1.0];
    let mut out = vec![0.0f32; w * h];
    for v in 0..h {
        for u in 0..w {
            let mut acc = 0.0;
            for (j, kv) in kernel.iter().enumerate() {
                for (i, ku) in kernel.iter().enumerate() {
                    let (x, y) = ((u + i).saturating_sub(1).min(w - 1), (v + j).saturating_sub(1).min(h - 1));
                    acc += kv * ku * raw[y * w + x];
                }
            }
            out[v * w + u] = acc / 16.0 * 2.0;
        }
    }
    out
}

/// The IR pair for active stereo, from the left and right cameras' z-depth (right camera at +x of the
/// left by the baseline). Returns `(left, right)` intensities.
pub fn ir_pair(
    left_depth: &[f32],
    right_depth: &[f32],
    albedo_left: &[u8],
    albedo_right: &[u8],
    k: &CameraIntrinsics,
    p: &StereoParams,
    seed: u64,
) -> (Vec<f32>, Vec<f32>) {
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let dots = dot_pattern(w, h, p.dot_density, seed);
    let mut rng = Rng::for_stage(seed, 2, "ir-noise");
    // Bilinear lookup in the pattern (the projector's image is continuous).
    let sample = |u: f64, v: f64| -> f32 {
        if u < 0.0 || v < 0.0 || u > (w - 1) as f64 || v > (h - 1) as f64 {
            return 0.0;
        }
        let (u0, v0) = (u.floor() as usize, v.floor() as usize);
        let (u1, v1) = ((u0 + 1).min(w - 1), (v0 + 1).min(h - 1));
        let (fu, fv) = ((u - u0 as f64) as f32, (v - v0 as f64) as f32);
        let top = dots[v0 * w + u0] * (1.0 - fu) + dots[v0 * w + u1] * fu;
        let bottom = dots[v1 * w + u0] * (1.0 - fu) + dots[v1 * w + u1] * fu;
        top * (1.0 - fv) + bottom * fv
    };
    let mut left = vec![0.0f32; w * h];
    let mut right = vec![0.0f32; w * h];
    for i in 0..w * h {
        let z = f64::from(left_depth[i]);
        let a = luminance(&albedo_left[3 * i..3 * i + 3]);
        if z > 0.0 {
            // The projector shares the left camera's centre and pixel grid: the dot lands on this pixel.
            left[i] = ((p.ambient + f64::from(dots[i])) * a.max(0.05) / z.max(0.2).powi(2) * 0.25) as f32;
        }
        left[i] += (p.noise_sigma * rng.gauss()) as f32;
    }
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            let z = f64::from(right_depth[i]);
            let a = luminance(&albedo_right[3 * i..3 * i + 3]);
            if z > 0.0 {
                // Right pixel → point in the right frame → left (projector) frame: + baseline along x.
                let x = (u as f64 - k.cx_px) / k.fx_px * z + p.baseline_m;
                let y = (v as f64 - k.cy_px) / k.fy_px * z;
                let (pu, pv) = (k.fx_px * x / z + k.cx_px, k.fy_px * y / z + k.cy_px);
                // Lit only if the projector sees this point (not occluded in the left depth).
                let (iu, iv) = (pu.round() as isize, pv.round() as isize);
                let seen = iu >= 0 && iv >= 0 && iu < w as isize && iv < h as isize && {
                    let zl = f64::from(left_depth[iv as usize * w + iu as usize]);
                    zl > 0.0 && (zl - z).abs() < 0.01 * z + 0.002
                };
                let dot = if seen { f64::from(sample(pu, pv)) } else { 0.0 };
                right[i] = ((p.ambient + dot) * a.max(0.05) / z.max(0.2).powi(2) * 0.25) as f32;
            }
            right[i] += (p.noise_sigma * rng.gauss()) as f32;
        }
    }
    (left, right)
}

/// Block matching on a rectified pair (left reference): SAD over a (2h+1)² window via integral
/// images, winner-take-all over `0..max_disparity`, uniqueness test, equiangular sub-pixel refinement.
/// Returns z-depth in metres (0 where matching failed).
pub fn block_match(left: &[f32], right: &[f32], k: &CameraIntrinsics, p: &StereoParams) -> Vec<f32> {
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let r = p.half_window_px;
    let n_d = p.max_disparity_px.min(w.saturating_sub(1));
    let mut cost = vec![f32::INFINITY; w * h * n_d];
    let mut integral = vec![0.0f64; (w + 1) * (h + 1)];
    for d in 0..n_d {
        // Integral image of |L(u, v) − R(u − d, v)|.
        for v in 0..h {
            let mut row = 0.0f64;
            for u in 0..w {
                let diff =
                    if u >= d { f64::from((left[v * w + u] - right[v * w + u - d]).abs()) } else { 1.0 };
                row += diff;
                integral[(v + 1) * (w + 1) + u + 1] = integral[v * (w + 1) + u + 1] + row;
            }
        }
        for v in r..h.saturating_sub(r) {
            for u in (r + d)..w.saturating_sub(r) {
                let (u0, u1, v0, v1) = (u - r, u + r + 1, v - r, v + r + 1);
                let s =
                    integral[v1 * (w + 1) + u1] - integral[v0 * (w + 1) + u1] - integral[v1 * (w + 1) + u0]
                        + integral[v0 * (w + 1) + u0];
                cost[(v * w + u) * n_d + d] = s as f32;
            }
        }
    }
    let mut out = vec![0.0f32; w * h];
    for v in 0..h {
        for u in 0..w {
            let c = &cost[(v * w + u) * n_d..(v * w + u + 1) * n_d];
            let (mut best, mut bd) = (f32::INFINITY, 0usize);
            for (d, &x) in c.iter().enumerate() {
                if x < best {
                    best = x;
                    bd = d;
                }
            }
            if !best.is_finite() || bd == 0 {
                continue;
            }
            // Uniqueness: the best must stand out from every disparity at least 2 px away.
            let second = c
                .iter()
                .enumerate()
                .filter(|(d, _)| d.abs_diff(bd) > 1)
                .map(|(_, &x)| x)
                .fold(f32::INFINITY, f32::min);
            if f64::from(second) < p.uniqueness * f64::from(best) {
                continue;
            }
            let mut disp = bd as f64;
            if bd + 1 < n_d && c[bd - 1].is_finite() && c[bd + 1].is_finite() {
                // Equiangular (V) fit, the right model for an L1 (SAD) cost.
                let (a, b, cc) = (f64::from(c[bd - 1]), f64::from(best), f64::from(c[bd + 1]));
                let denom = a.max(cc) - b;
                if denom > 0.0 {
                    disp += 0.5 * (a - cc) / denom;
                }
            }
            let z = p.baseline_m * k.fx_px / disp;
            if z >= p.range_m[0] && z <= p.range_m[1] {
                out[v * w + u] = z as f32;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k() -> CameraIntrinsics {
        CameraIntrinsics { width_px: 96, height_px: 64, fx_px: 80.0, fy_px: 80.0, cx_px: 47.5, cy_px: 31.5 }
    }

    #[test]
    fn stereo_recovers_a_fronto_parallel_plane() {
        let k = k();
        let z = 0.6f32;
        let depth = vec![z; 96 * 64];
        let albedo = vec![200u8; 96 * 64 * 3];
        let p = StereoParams { max_disparity_px: 20, ..Default::default() };
        let (l, r) = ir_pair(&depth, &depth, &albedo, &albedo, &k, &p, 3);
        let est = block_match(&l, &r, &k, &p);
        let valid: Vec<f32> = est.iter().copied().filter(|&d| d > 0.0).collect();
        assert!(valid.len() > 96 * 64 / 2, "only {} valid pixels", valid.len());
        let mut sorted = valid.clone();
        sorted.sort_by(f32::total_cmp);
        let median = sorted[sorted.len() / 2];
        assert!((median - z).abs() < 0.01, "median stereo depth {median} vs {z}");
    }

    #[test]
    fn kinect_noise_grows_with_depth_and_is_seeded() {
        let k = CameraIntrinsics { fx_px: 605.0, fy_px: 605.0, ..k() };
        let rgb = vec![180u8; 96 * 64 * 3];
        let spread = |z: f32| {
            let d = kinect(&vec![z; 96 * 64], &rgb, &k, &KinectParams::default(), 1);
            let v: Vec<f32> = d.into_iter().filter(|&x| x > 0.0).collect();
            let m = v.iter().sum::<f32>() / v.len() as f32;
            (v.iter().map(|x| (x - m).powi(2)).sum::<f32>() / v.len() as f32).sqrt()
        };
        assert!(spread(3.0) > 3.0 * spread(0.8));
        let a = kinect(&vec![1.0; 96 * 64], &rgb, &k, &KinectParams::default(), 9);
        assert_eq!(a, kinect(&vec![1.0; 96 * 64], &rgb, &k, &KinectParams::default(), 9));
    }
}

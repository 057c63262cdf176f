//! Active stereo as an Intel RealSense D435 does it, simulated physically.
//!
//! The rig: two IR cameras 50 mm apart (D435 datasheet), a projector of a pseudo-random dot pattern
//! at the left camera (on the device it sits between them; the shadow it casts falls on the same
//! side). The IR images are formed from the rendered z-depth of both cameras: intensity =
//! (ambient + dot) · IR albedo / z², one auto-exposure gain for the pair (the mean of the lit scene
//! set to mid-range), clipping at full scale, shot and read noise. Depth comes back from census
//! block matching on the pair: a texture filter, a 7×7 census transform, Hamming costs summed over
//! a 9×9 window, winner-take-all over the disparity range, a uniqueness ratio, a left-right
//! consistency check and parabolic sub-pixel refinement on the intensities (the D4 ASIC's pipeline
//! in outline: census matching, texture thresholds, a "second peak" uniqueness threshold and a
//! left-right check, as its advanced-mode parameters and Intel's D400 tuning guide describe).
//!
//! Holes come from the physics, where a D435 has them: occlusion shadows (pixels the projector or
//! the right camera cannot see fail the left-right check), dark surfaces (the pattern drowns in
//! noise), bare metal (little diffuse return) and glossy highlights (clipped, no pattern), glass
//! (the pattern passes through), structures thinner than the matching window, and out of range
//! (closer than the largest disparity searched). Error against distance follows the disparity
//! error: RMS depth error ≈ z² · σ_d / (f · B); Intel's guide quotes σ_d ≈ 0.08 px sub-pixel RMS
//! for a well-textured target, and `reports/sensors.md` measures what this model achieves.

use super::{SensorView, in_highlight, luminance, normals_from_depth};
use posebench_core::rng::Rng;
use posebench_core::{CameraIntrinsics, Finish};
use rayon::prelude::*;

/// Active-stereo parameters. `Default`: a D435 (50 mm baseline) with its projector on.
#[derive(Clone, Debug, PartialEq)]
pub struct StereoParams {
    /// Baseline, m (the right camera sits at +x of the left). Default 0.05 (D435).
    pub baseline_m: f64,
    /// Half size of the census transform, px (7×7 census: 3). Default 3.
    pub census_half_px: usize,
    /// Half window of the cost aggregation, px (9×9: 4). Default 4.
    pub half_window_px: usize,
    /// Largest disparity searched, px. Default 112 (≈ 0.27 m nearest at 605 px focal length).
    pub max_disparity_px: usize,
    /// Fraction of projector pixels that carry a dot. Default 0.3.
    pub dot_density: f64,
    /// Ambient (flood) IR level relative to a dot. Default 0.1.
    pub ambient: f64,
    /// Auto-exposure target: the mean lit intensity, of full scale. Default 0.3.
    pub exposure_target: f64,
    /// Read noise σ, of full scale. Default 0.004.
    pub read_noise: f64,
    /// Shot noise: σ² = gain · intensity, of full scale. Default 0.0006.
    pub shot_noise_gain: f64,
    /// The best cost must be under this fraction of the second peak (≥ 2 px away). Default 0.9.
    pub uniqueness: f64,
    /// Largest left-right disagreement kept, px. Default 1.
    pub lr_max_px: f64,
    /// Texture filter (the D4's texture difference and count thresholds): a pixel is matched only
    /// if at least `texture_count` of its census neighbours differ from it by more than
    /// `texture_diff` (of full scale). Default 0.02 and 12.
    pub texture_diff: f64,
    /// See `texture_diff`. Default 12.
    pub texture_count: u32,
    /// IR albedo factor by finish, in [`Finish::ALL`] order (matte, glossy, metal, transparent):
    /// the diffuse return relative to a matte surface of the same colour. Default 1, 0.8, 0.12, 0.04.
    pub finish_albedo: [f64; 4],
    /// Cosine to the camera above which a glossy or metal surface reflects the projector straight
    /// back (clipped). Default 0.985 (≈ 10°).
    pub highlight_cos: f64,
    /// Valid range, m. Default 0.2–6.
    pub range_m: [f64; 2],
}

impl Default for StereoParams {
    fn default() -> Self {
        StereoParams {
            baseline_m: 0.05,
            census_half_px: 3,
            half_window_px: 4,
            max_disparity_px: 112,
            dot_density: 0.3,
            ambient: 0.1,
            exposure_target: 0.3,
            read_noise: 0.004,
            shot_noise_gain: 0.0006,
            uniqueness: 0.9,
            lr_max_px: 1.0,
            texture_diff: 0.02,
            texture_count: 12,
            finish_albedo: [1.0, 0.8, 0.12, 0.04],
            highlight_cos: 0.985,
            range_m: [0.2, 6.0],
        }
    }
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

/// The diffuse IR return of a pixel (before the inverse-square fall-off), and whether it is in a
/// specular highlight. (Glass returns no pattern at all: the dots pass through it; see `ir_pair`.)
fn reflectance(view: &SensorView, normals: &[Option<[f64; 3]>], i: usize, p: &StereoParams) -> (f64, bool) {
    let w = view.k.width_px as usize;
    let finish = view.finish_hxw[i];
    let albedo = luminance(&view.rgb_hxwx3[3 * i..3 * i + 3]).max(0.02) * p.finish_albedo[finish.index()];
    (albedo, in_highlight(finish, normals[i], (i % w, i / w), view.k, p.highlight_cos))
}

/// The IR pair for active stereo, from the left and right cameras' views (right camera at +x of
/// the left by the baseline). Returns `(left, right)` intensities in [0, 1] (full scale).
pub fn ir_pair(left: &SensorView, right: &SensorView, p: &StereoParams, seed: u64) -> (Vec<f32>, Vec<f32>) {
    let k = left.k;
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let dots = dot_pattern(w, h, p.dot_density, seed);
    // Bilinear lookup in the pattern (the projector's image is continuous).
    let sample = |u: f64, v: f64| -> f64 {
        if u < 0.0 || v < 0.0 || u > (w - 1) as f64 || v > (h - 1) as f64 {
            return 0.0;
        }
        let (u0, v0) = (u.floor() as usize, v.floor() as usize);
        let (u1, v1) = ((u0 + 1).min(w - 1), (v0 + 1).min(h - 1));
        let (fu, fv) = ((u - u0 as f64) as f32, (v - v0 as f64) as f32);
        let top = dots[v0 * w + u0] * (1.0 - fu) + dots[v0 * w + u1] * fu;
        let bottom = dots[v1 * w + u0] * (1.0 - fu) + dots[v1 * w + u1] * fu;
        f64::from(top * (1.0 - fv) + bottom * fv)
    };
    let (nl, nr) = (normals_from_depth(left.depth_hxw_m, k), normals_from_depth(right.depth_hxw_m, k));
    // Radiance before exposure; `f64::INFINITY` marks a highlight (clipped whatever the gain).
    let mut raw_l = vec![0.0f64; w * h];
    let mut raw_r = vec![0.0f64; w * h];
    for i in 0..w * h {
        let z = f64::from(left.depth_hxw_m[i]);
        if z > 0.0 {
            // The projector shares the left camera's centre and pixel grid: the dot lands on this pixel.
            let (a, highlight) = reflectance(left, &nl, i, p);
            raw_l[i] = if highlight {
                f64::INFINITY
            } else {
                (p.ambient + f64::from(dots[i])) * a / z.max(0.1).powi(2)
            };
        }
    }
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            let z = f64::from(right.depth_hxw_m[i]);
            if z <= 0.0 {
                continue;
            }
            // Right pixel → point in the right frame → left (projector) frame: + baseline along x.
            let x = (u as f64 - k.cx_px) / k.fx_px * z + p.baseline_m;
            let y = (v as f64 - k.cy_px) / k.fy_px * z;
            let (pu, pv) = (k.fx_px * x / z + k.cx_px, k.fy_px * y / z + k.cy_px);
            // Lit only if the projector sees this point (not occluded in the left depth).
            let (iu, iv) = (pu.round() as isize, pv.round() as isize);
            let seen = iu >= 0 && iv >= 0 && iu < w as isize && iv < h as isize && {
                let zl = f64::from(left.depth_hxw_m[iv as usize * w + iu as usize]);
                zl > 0.0 && (zl - z).abs() < 0.01 * z + 0.002
            };
            let dot = if seen && right.finish_hxw[i] != Finish::Transparent { sample(pu, pv) } else { 0.0 };
            let (a, highlight) = reflectance(right, &nr, i, p);
            raw_r[i] =
                if highlight && seen { f64::INFINITY } else { (p.ambient + dot) * a / z.max(0.1).powi(2) };
        }
    }
    // Auto exposure: one gain for the pair, the mean lit (finite) intensity of the left image at target.
    let (sum, n) =
        raw_l.iter().filter(|x| x.is_finite() && **x > 0.0).fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    let gain = if n > 0 && sum > 0.0 { p.exposure_target * n as f64 / sum } else { 1.0 };
    let mut rng = Rng::for_stage(seed, 2, "ir-noise");
    let mut expose = |raw: &[f64]| -> Vec<f32> {
        raw.iter()
            .map(|&x| {
                let s = (x * gain).min(1.0);
                let sigma = (p.read_noise * p.read_noise + p.shot_noise_gain * s).sqrt();
                (s + sigma * rng.gauss()).clamp(0.0, 1.0) as f32
            })
            .collect()
    };
    let l = expose(&raw_l);
    let r = expose(&raw_r);
    (l, r)
}

/// How many census neighbours of each pixel differ from it by more than `diff` (the texture filter).
fn texture(img: &[f32], w: usize, h: usize, c: usize, diff: f64) -> Vec<u32> {
    let mut out = vec![0u32; w * h];
    for v in c..h.saturating_sub(c) {
        for u in c..w.saturating_sub(c) {
            let centre = f64::from(img[v * w + u]);
            let mut n = 0;
            for dv in 0..=2 * c {
                for du in 0..=2 * c {
                    n += u32::from((f64::from(img[(v + dv - c) * w + u + du - c]) - centre).abs() > diff);
                }
            }
            out[v * w + u] = n;
        }
    }
    out
}

/// The census transform: one bit per neighbour in a (2c+1)² square (centre left out), set where
/// the neighbour is brighter than the centre. Border pixels get 0.
fn census(img: &[f32], w: usize, h: usize, c: usize) -> Vec<u64> {
    let mut out = vec![0u64; w * h];
    let c = c.min(3); // 7×7 − 1 = 48 bits fit a u64
    for v in c..h.saturating_sub(c) {
        for u in c..w.saturating_sub(c) {
            let centre = img[v * w + u];
            let mut bits = 0u64;
            for dv in 0..=2 * c {
                for du in 0..=2 * c {
                    if dv == c && du == c {
                        continue;
                    }
                    bits = (bits << 1) | u64::from(img[(v + dv - c) * w + u + du - c] > centre);
                }
            }
            out[v * w + u] = bits;
        }
    }
    out
}

/// Block matching on a rectified pair (left reference) as documented in the module: census costs
/// aggregated over a (2h+1)² window, one image row at a time (memory O(w · disparities)).
/// Returns z-depth in metres (0 where matching failed).
pub fn block_match(left: &[f32], right: &[f32], k: &CameraIntrinsics, p: &StereoParams) -> Vec<f32> {
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let r = p.half_window_px;
    let c = p.census_half_px.min(3);
    let n_d = p.max_disparity_px.min(w.saturating_sub(1)).max(1);
    let (cl, cr) = (census(left, w, h, c), census(right, w, h, c));
    let textured = texture(left, w, h, c, p.texture_diff);
    let margin = r + c;
    let mut out = vec![0.0f32; w * h];
    if h <= 2 * margin || w <= 2 * margin {
        return out;
    }
    // Column sums over the window rows of the Hamming cost, per disparity: col[d * w + u].
    let ham = |v: usize, u: usize, d: usize| -> u32 { (cl[v * w + u] ^ cr[v * w + u - d]).count_ones() };
    // Bands of rows in parallel, each with its own running column sums.
    let rows = h - 2 * margin;
    let n_bands = rayon::current_num_threads().clamp(1, 16).min(rows);
    let bands: Vec<(usize, usize)> =
        (0..n_bands).map(|b| (margin + rows * b / n_bands, margin + rows * (b + 1) / n_bands)).collect();
    let band_out: Vec<Vec<f32>> = bands
        .par_iter()
        .map(|&(v0, v1)| {
            let mut out = vec![0.0f32; (v1 - v0) * w];
            let mut col = vec![0u32; n_d * w];
            let mut agg = vec![u32::MAX; w * n_d]; // agg[u * n_d + d]
            for v in v0..v1 {
                if v == v0 {
                    for d in 0..n_d {
                        for u in d..w {
                            col[d * w + u] = (v - r..=v + r).map(|y| ham(y, u, d)).sum();
                        }
                    }
                } else {
                    for d in 0..n_d {
                        for u in d..w {
                            col[d * w + u] = col[d * w + u] + ham(v + r, u, d) - ham(v - r - 1, u, d);
                        }
                    }
                }
                agg.fill(u32::MAX);
                for d in 0..n_d {
                    let lo = margin + d;
                    if lo >= w - margin {
                        continue;
                    }
                    let mut s: u32 = (lo - r..=lo + r).map(|u| col[d * w + u]).sum();
                    for u in lo..w - margin {
                        if u > lo {
                            s = s + col[d * w + u + r] - col[d * w + u - r - 1];
                        }
                        agg[u * n_d + d] = s;
                    }
                }
                // Right-reference winners from the same costs: right pixel ur matches left ur + d.
                let mut right_best = vec![usize::MAX; w];
                for (ur, slot) in right_best.iter_mut().enumerate() {
                    let mut best = u32::MAX;
                    for d in 0..n_d {
                        let ul = ur + d;
                        if ul >= w {
                            break;
                        }
                        let x = agg[ul * n_d + d];
                        if x < best {
                            best = x;
                            *slot = d;
                        }
                    }
                }
                for u in margin..w - margin {
                    if textured[v * w + u] < p.texture_count {
                        continue;
                    }
                    let cost = &agg[u * n_d..(u + 1) * n_d];
                    let (mut best, mut bd) = (u32::MAX, 0usize);
                    for (d, &x) in cost.iter().enumerate() {
                        if x < best {
                            best = x;
                            bd = d;
                        }
                    }
                    if best == u32::MAX || bd == 0 || bd + 1 >= n_d {
                        continue;
                    }
                    let second = cost
                        .iter()
                        .enumerate()
                        .filter(|(d, _)| d.abs_diff(bd) > 1)
                        .map(|(_, &x)| x)
                        .min()
                        .unwrap_or(u32::MAX);
                    if f64::from(best) > p.uniqueness * f64::from(second) {
                        continue;
                    }
                    let rb = right_best[u - bd];
                    if rb == usize::MAX || (rb as f64 - bd as f64).abs() > p.lr_max_px {
                        continue;
                    }
                    // Sub-pixel: census costs are too coarse to interpolate (they lock to whole pixels), so
                    // the fit is on the zero-mean SSD of the intensities over the same window.
                    let ssd = |d: usize| -> f64 {
                        let mut sum = 0.0f64;
                        let (mut ml, mut mr) = (0.0f64, 0.0f64);
                        for y in v - r..=v + r {
                            for x in u - r..=u + r {
                                ml += f64::from(left[y * w + x]);
                                mr += f64::from(right[y * w + x - d]);
                            }
                        }
                        let n = ((2 * r + 1) * (2 * r + 1)) as f64;
                        let off = (ml - mr) / n;
                        for y in v - r..=v + r {
                            for x in u - r..=u + r {
                                let e = f64::from(left[y * w + x]) - f64::from(right[y * w + x - d]) - off;
                                sum += e * e;
                            }
                        }
                        sum
                    };
                    if u < bd + 1 + r {
                        continue;
                    }
                    let (a, b, cc) = (ssd(bd - 1), ssd(bd), ssd(bd + 1));
                    let denom = a - 2.0 * b + cc;
                    let delta = if denom > 0.0 { (0.5 * (a - cc) / denom).clamp(-0.5, 0.5) } else { 0.0 };
                    let disp = bd as f64 + delta;
                    let z = p.baseline_m * k.fx_px / disp;
                    if z >= p.range_m[0] && z <= p.range_m[1] {
                        out[(v - v0) * w + u] = z as f32;
                    }
                }
            }
            out
        })
        .collect();
    for (&(v0, v1), band) in bands.iter().zip(band_out) {
        out[v0 * w..v1 * w].copy_from_slice(&band);
    }
    out
}

/// The whole model: the IR pair from the two views, then block matching.
pub fn stereo(left: &SensorView, right: &SensorView, p: &StereoParams, seed: u64) -> Vec<f32> {
    let (l, r) = ir_pair(left, right, p, seed);
    block_match(&l, &r, left.k, p)
}

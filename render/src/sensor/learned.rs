//! A learned stereo network (FoundationStereo, RAFT-Stereo and their kind), the paper's depth,
//! modelled by the structure of its errors rather than run: such networks return a dense disparity
//! map, accurate to a fraction of a pixel on textured and textureless surfaces alike, whose errors
//! are smooth (they come from a coarse-to-fine cost volume, not per-pixel matching), concentrate at
//! depth edges (the foreground bleeds into the background over a few pixels, leaving "flying
//! pixels" in between), swallow structures thinner than a few pixels into the background, and are
//! unreliable on glass (the network guesses a surface between the glass and what lies behind).
//!
//! Parameters and where they come from (assumptions are said to be):
//! - Disparity error: a smooth random field of σ 0.2 px (16 px correlation length) plus 0.05 px of
//!   pixel noise. Published zero-shot end-point errors of these networks on Middlebury and ETH3D are
//!   a few tenths of a pixel on average including edges and occlusions (FoundationStereo, Wen et al.
//!   2025, and the RAFT-Stereo baselines it compares with); the split between smooth field and pixel
//!   noise is an assumption. Depth error therefore grows as z² / (f · B): with a 50 mm baseline and
//!   a 605 px focal length, 0.2 px is ≈ 0.7 % of depth at 1 m and 1.3 % at 2 m.
//! - Edges: within 1 px of a depth jump over 4 % (a 3 px wide zone across the edge), depth moves
//!   50 % of the way to the mean of its 5×5 neighbourhood (bleeding; an assumption matched to the
//!   1–3 px edge fattening visible in published disparity maps).
//! - Thin structures: parts of an object under 3 px wide (gone after a 3×3 opening of its mask)
//!   take the depth of what is behind them (the farthest depth in a 7×7 neighbourhood).
//! - Glass: depth of a transparent surface is pulled 50 % of the way towards the background behind
//!   it (the farthest depth in a 15×15 neighbourhood) with a further 3 % smooth relative error; an
//!   assumption.
//! - Range: dense from 0.2 m to 10 m (beyond that disparity falls under the error).

use super::SensorView;
use crate::noise::smooth_field;
use posebench_core::Finish;
use posebench_core::rng::Rng;

/// Learned-stereo parameters. `Default` as in the module docs.
#[derive(Clone, Debug, PartialEq)]
pub struct LearnedStereoParams {
    /// Baseline of the stereo pair, m. Default 0.05.
    pub baseline_m: f64,
    /// σ of the smooth disparity error field, px. Default 0.2.
    pub field_sigma_px: f64,
    /// Correlation length of the field (its grid spacing), px. Default 16.
    pub field_cell_px: usize,
    /// σ of the per-pixel disparity noise, px. Default 0.05.
    pub pixel_sigma_px: f64,
    /// Relative depth jump that makes an edge. Default 0.04.
    pub edge_jump_rel: f64,
    /// Half width of the edge band, px. Default 1.
    pub edge_band_px: usize,
    /// How far an edge pixel moves to its neighbourhood mean. Default 0.5.
    pub edge_bleed: f64,
    /// Structures narrower than 2·r + 1 px are lost. Default 1.
    pub thin_radius_px: usize,
    /// How far a glass pixel moves towards the background. Default 0.5.
    pub glass_pull: f64,
    /// Valid range, m. Default 0.2–10.
    pub range_m: [f64; 2],
}

impl Default for LearnedStereoParams {
    fn default() -> Self {
        LearnedStereoParams {
            baseline_m: 0.05,
            field_sigma_px: 0.2,
            field_cell_px: 16,
            pixel_sigma_px: 0.05,
            edge_jump_rel: 0.04,
            edge_band_px: 1,
            edge_bleed: 0.5,
            thin_radius_px: 1,
            glass_pull: 0.5,
            range_m: [0.2, 10.0],
        }
    }
}

/// The farthest valid depth in a (2r+1)² neighbourhood.
fn farthest(depth: &[f32], w: usize, h: usize, u: usize, v: usize, r: usize) -> f32 {
    let mut m = 0.0f32;
    for y in v.saturating_sub(r)..(v + r + 1).min(h) {
        for x in u.saturating_sub(r)..(u + r + 1).min(w) {
            m = m.max(depth[y * w + x]);
        }
    }
    m
}

/// Applies the learned-stereo model to a view, seeded. Needs the instance image to find thin parts.
pub fn learned_stereo(
    view: &SensorView,
    instance_hxw: &[u32],
    p: &LearnedStereoParams,
    seed: u64,
) -> Vec<f32> {
    let k = view.k;
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let depth = view.depth_hxw_m;
    let mut rng = Rng::for_stage(seed, 0, "learned-stereo");
    let field = smooth_field(w, h, p.field_cell_px, p.field_sigma_px, &mut rng);
    let glass_field = smooth_field(w, h, p.field_cell_px, 0.03, &mut rng);
    // 1. Geometry the network gets wrong: thin parts and glass take (some of) the background.
    let mut z: Vec<f32> = depth.to_vec();
    let r = p.thin_radius_px;
    if r > 0 {
        let same = |u: isize, v: isize, id: u32| -> bool {
            u >= 0
                && v >= 0
                && (u as usize) < w
                && (v as usize) < h
                && instance_hxw[v as usize * w + u as usize] == id
        };
        let ri = r as isize;
        // Opening = erosion then dilation: a pixel survives if some (2r+1)² square inside the
        // mask contains it.
        let eroded: Vec<bool> = (0..w * h)
            .map(|i| {
                let (u, v, id) = ((i % w) as isize, (i / w) as isize, instance_hxw[i]);
                id != 0 && (-ri..=ri).all(|dv| (-ri..=ri).all(|du| same(u + du, v + dv, id)))
            })
            .collect();
        for i in 0..w * h {
            let id = instance_hxw[i];
            if id == 0 {
                continue;
            }
            let (u, v) = ((i % w) as isize, (i / w) as isize);
            let kept = (-ri..=ri).any(|dv| {
                (-ri..=ri).any(|du| {
                    let (x, y) = (u + du, v + dv);
                    x >= 0
                        && y >= 0
                        && (x as usize) < w
                        && (y as usize) < h
                        && eroded[y as usize * w + x as usize]
                        && instance_hxw[y as usize * w + x as usize] == id
                })
            });
            if !kept {
                z[i] = farthest(depth, w, h, i % w, i / w, 3);
            }
        }
    }
    for i in 0..w * h {
        if view.finish_hxw[i] == Finish::Transparent && depth[i] > 0.0 {
            let behind = farthest(depth, w, h, i % w, i / w, 7);
            let zi = f64::from(depth[i]);
            let pulled = zi + p.glass_pull * (f64::from(behind) - zi);
            z[i] = (pulled * (1.0 + glass_field[i])) as f32;
        }
    }
    // 2. Edges bleed: pixels near a depth jump move towards their neighbourhood mean.
    let b = p.edge_band_px;
    let mut bled = z.clone();
    if b > 0 {
        for v in 0..h {
            for u in 0..w {
                let zi = z[v * w + u];
                if zi <= 0.0 {
                    continue;
                }
                let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
                for y in v.saturating_sub(b)..(v + b + 1).min(h) {
                    for x in u.saturating_sub(b)..(u + b + 1).min(w) {
                        let zz = z[y * w + x];
                        if zz > 0.0 {
                            lo = lo.min(zz);
                            hi = hi.max(zz);
                        }
                    }
                }
                if f64::from(hi - lo) <= p.edge_jump_rel * f64::from(lo) {
                    continue;
                }
                let (mut s, mut n) = (0.0f64, 0usize);
                for y in v.saturating_sub(2)..(v + 3).min(h) {
                    for x in u.saturating_sub(2)..(u + 3).min(w) {
                        let zz = z[y * w + x];
                        if zz > 0.0 {
                            s += f64::from(zz);
                            n += 1;
                        }
                    }
                }
                let mean = s / n.max(1) as f64;
                bled[v * w + u] = (f64::from(zi) + p.edge_bleed * (mean - f64::from(zi))) as f32;
            }
        }
    }
    // 3. Disparity error, then back to depth; dense inside the range.
    let bf = p.baseline_m * k.fx_px;
    let mut out = vec![0.0f32; w * h];
    for i in 0..w * h {
        let zi = f64::from(bled[i]);
        let noise = rng.gauss();
        if zi <= 0.0 {
            continue;
        }
        let d = bf / zi + field[i] + p.pixel_sigma_px * noise;
        if d <= 0.0 {
            continue;
        }
        let zn = bf / d;
        if zn >= p.range_m[0] && zn <= p.range_m[1] {
            out[i] = zn as f32;
        }
    }
    out
}

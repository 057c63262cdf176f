//! A structured-light sensor of the Kinect v1 class, after Handa et al. 2014 (ICL-NUIM) and
//! Nguyen et al. 2012: lateral jitter of the sampling position (σ 0.5 px), axial noise growing with
//! depth (σ_z = 1.2 mm + 1.9 mm·(z − 0.4 m)², Nguyen et al.'s fit, ≈ 4 mm at 1.6 m; Khoshelham and
//! Elberink 2012 measure a few mm at 1 m rising to 4 cm at 5 m), disparity quantisation (1/8 px at a
//! 7.5 cm baseline), dropout at depth edges and on dark surfaces, and a 0.3–4 m range. Dropout by
//! finish is an assumption (no published rates): the pattern is lost on glass and mirrored by bare
//! metal facing away, and glazed surfaces lose it only in their highlight.

use super::{SensorView, in_highlight, luminance, normals_from_depth};
use posebench_core::rng::Rng;

/// Kinect-style noise parameters. `Default` as in the module docs.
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
    /// Dropout probability by finish, in [`posebench_core::Finish::ALL`] order (matte, glossy, metal, transparent).
    /// Default 0, 0.02, 0.4, 0.85.
    pub finish_dropout: [f64; 4],
    /// Cosine to the camera above which a glossy or metal surface is in its highlight (saturated,
    /// no reading). Default 0.985 (≈ 10°).
    pub highlight_cos: f64,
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
            finish_dropout: [0.0, 0.02, 0.4, 0.85],
            highlight_cos: 0.985,
        }
    }
}

/// Applies the Kinect model to a z-depth map (0 = no data), seeded.
pub fn kinect(view: &SensorView, p: &KinectParams, seed: u64) -> Vec<f32> {
    let (k, depth_hxw_m, rgb_hxwx3) = (view.k, view.depth_hxw_m, view.rgb_hxwx3);
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let normals = normals_from_depth(depth_hxw_m, k);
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
            let finish_roll = rng.unit();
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
            let finish = view.finish_hxw[i];
            if finish_roll < p.finish_dropout[finish.index()]
                || in_highlight(finish, normals[i], (su as usize, sv as usize), k, p.highlight_cos)
            {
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

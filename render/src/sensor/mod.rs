//! Depth-sensor models applied to the renderer's perfect z-depth. Each model is calibrated against
//! published figures of the device or method it names; the figures and their sources are on the
//! parameter structs, and `reports/sensors.md` measures every model on zero-shot-20's views.
//!
//! - [`DepthModel::Perfect`]: the rendered metric z-depth.
//! - [`DepthModel::Kinect`] ([`kinect`]): a structured-light sensor (Kinect v1 class).
//! - [`DepthModel::Stereo`] ([`stereo`]): active stereo as an Intel RealSense D435 does it, simulated
//!   physically: a projected IR dot pattern seen by a left/right camera pair, census block matching.
//! - [`DepthModel::LearnedStereo`] ([`learned`]): a learned stereo network such as FoundationStereo
//!   (the paper's depth), modelled by its error structure: dense, smooth disparity error, bleeding at
//!   depth edges, lost thin structures, unreliable glass.
//!
//! Every model sees per pixel the perfect z-depth, the RGB image (luminance stands in for IR
//! albedo) and the surface [`Finish`] of what the pixel shows.

pub mod kinect;
pub mod learned;
pub mod stereo;

pub use kinect::{KinectParams, kinect};
pub use learned::{LearnedStereoParams, learned_stereo};
pub use stereo::{StereoParams, block_match, ir_pair, stereo};

use posebench_core::{CameraIntrinsics, Finish};

/// Which depth the predictor gets.
#[derive(Clone, Debug, PartialEq)]
pub enum DepthModel {
    /// Rendered z-depth.
    Perfect,
    /// Structured-light noise and dropout.
    Kinect(KinectParams),
    /// Active stereo with block matching (needs the right camera's render).
    Stereo(StereoParams),
    /// A learned stereo network's error structure.
    LearnedStereo(LearnedStereoParams),
}

/// One camera's perfect view, as the sensor models read it.
#[derive(Clone, Copy, Debug)]
pub struct SensorView<'a> {
    /// Intrinsics (width and height give the image size).
    pub k: &'a CameraIntrinsics,
    /// Metric z-depth, 0 where nothing was hit.
    pub depth_hxw_m: &'a [f32],
    /// RGB8 (its luminance stands in for the IR albedo).
    pub rgb_hxwx3: &'a [u8],
    /// Surface finish per pixel.
    pub finish_hxw: &'a [Finish],
}

/// Luminance in [0, 1] of an RGB8 pixel.
pub fn luminance(rgb: &[u8]) -> f64 {
    (0.2126 * f64::from(rgb[0]) + 0.7152 * f64::from(rgb[1]) + 0.0722 * f64::from(rgb[2])) / 255.0
}

/// Unit surface normals (camera frame, facing the camera) from a z-depth map by central differences;
/// `None` where a neighbour is missing or across a depth jump over 5 %.
pub(crate) fn normals_from_depth(depth: &[f32], k: &CameraIntrinsics) -> Vec<Option<[f64; 3]>> {
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let point = |u: usize, v: usize| -> Option<[f64; 3]> {
        let z = f64::from(depth[v * w + u]);
        (z > 0.0).then(|| [(u as f64 - k.cx_px) / k.fx_px * z, (v as f64 - k.cy_px) / k.fy_px * z, z])
    };
    let mut out = vec![None; w * h];
    for v in 1..h.saturating_sub(1) {
        for u in 1..w.saturating_sub(1) {
            let (Some(c), Some(l), Some(r), Some(t), Some(b)) =
                (point(u, v), point(u - 1, v), point(u + 1, v), point(u, v - 1), point(u, v + 1))
            else {
                continue;
            };
            if [l, r, t, b].iter().any(|p| (p[2] - c[2]).abs() > 0.05 * c[2]) {
                continue;
            }
            let du = [r[0] - l[0], r[1] - l[1], r[2] - l[2]];
            let dv = [b[0] - t[0], b[1] - t[1], b[2] - t[2]];
            let mut n =
                [du[1] * dv[2] - du[2] * dv[1], du[2] * dv[0] - du[0] * dv[2], du[0] * dv[1] - du[1] * dv[0]];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            if len <= 0.0 {
                continue;
            }
            // Face the camera (the view ray is +z from the centre).
            let s = if n[0] * c[0] + n[1] * c[1] + n[2] * c[2] > 0.0 { -1.0 } else { 1.0 } / len;
            n = [n[0] * s, n[1] * s, n[2] * s];
            out[v * w + u] = Some(n);
        }
    }
    out
}

/// Whether pixel `(u, v)` of a glossy or metal surface is in its specular highlight: its normal
/// within `highlight_cos` of the direction back to the camera (and projector beside it).
pub(crate) fn in_highlight(
    finish: Finish,
    normal: Option<[f64; 3]>,
    (u, v): (usize, usize),
    k: &CameraIntrinsics,
    highlight_cos: f64,
) -> bool {
    matches!(finish, Finish::Glossy | Finish::Metal)
        && normal.is_some_and(|n| facing_cosine(n, u, v, k) > highlight_cos)
}

/// Cosine between a pixel's normal and the direction back to the camera (1: facing it head on).
pub(crate) fn facing_cosine(n: [f64; 3], u: usize, v: usize, k: &CameraIntrinsics) -> f64 {
    let ray = [(u as f64 - k.cx_px) / k.fx_px, (v as f64 - k.cy_px) / k.fy_px, 1.0];
    let len = (ray[0] * ray[0] + ray[1] * ray[1] + 1.0).sqrt();
    -(n[0] * ray[0] + n[1] * ray[1] + n[2] * ray[2]) / len
}

#[cfg(test)]
mod tests {
    //! Each model on a canonical scene: fronto-parallel rectangles in front of a wall, rasterised
    //! exactly for the left camera and for the right camera of the pair.
    use super::*;

    const W: usize = 240;
    const H: usize = 180;
    const F: f64 = 220.0;

    fn k() -> CameraIntrinsics {
        CameraIntrinsics {
            width_px: W as u32,
            height_px: H as u32,
            fx_px: F,
            fy_px: F,
            cx_px: 119.5,
            cy_px: 89.5,
        }
    }

    /// A rectangle at depth `z_m` spanning `x`/`y` (m, left-camera frame), with a grey level and a finish.
    struct Rect {
        x: [f64; 2],
        y: [f64; 2],
        z_m: f64,
        grey: u8,
        finish: Finish,
        id: u32,
    }

    /// The canonical scene: a wall at 1.6 m; a matte box at 0.97 m (11.3 px of disparity);
    /// a black patch (1 % reflectance, velvet-like), a glass pane, a metal plate facing the camera
    /// on its axis; a thin pole (2 px at 0.9 m).
    fn scene() -> Vec<Rect> {
        let r = |x: [f64; 2], y: [f64; 2], z_m, grey, finish, id| Rect { x, y, z_m, grey, finish, id };
        vec![
            r([-10.0, 10.0], [-10.0, 10.0], 1.6, 150, Finish::Matte, 0),
            r([-0.45, -0.15], [-0.2, 0.2], 0.97, 160, Finish::Matte, 1),
            r([0.2, 0.45], [-0.45, -0.25], 1.2, 3, Finish::Matte, 2),
            r([0.2, 0.45], [-0.1, 0.1], 1.2, 200, Finish::Transparent, 3),
            r([-0.08, 0.08], [-0.08, 0.08], 1.2, 170, Finish::Metal, 4),
            r([0.12, 0.12 + 2.0 * 0.9 / F], [-0.3, 0.3], 0.9, 160, Finish::Matte, 5),
        ]
    }

    struct Raster {
        depth: Vec<f32>,
        rgb: Vec<u8>,
        finish: Vec<Finish>,
        id: Vec<u32>,
    }

    /// Rasterises the scene for a camera at `+offset_m` along x of the left camera.
    fn raster(rects: &[Rect], offset_m: f64) -> Raster {
        let mut out = Raster {
            depth: vec![0.0; W * H],
            rgb: vec![0; W * H * 3],
            finish: vec![Finish::Matte; W * H],
            id: vec![0; W * H],
        };
        let k = k();
        for v in 0..H {
            for u in 0..W {
                let i = v * W + u;
                for r in rects {
                    let x = (u as f64 + 0.5 - 0.5 - k.cx_px) / F * r.z_m + offset_m;
                    let y = (v as f64 - k.cy_px) / F * r.z_m;
                    let inside = x >= r.x[0] && x < r.x[1] && y >= r.y[0] && y < r.y[1];
                    if inside && (out.depth[i] == 0.0 || r.z_m < f64::from(out.depth[i])) {
                        out.depth[i] = r.z_m as f32;
                        out.rgb[3 * i..3 * i + 3].fill(r.grey);
                        out.finish[i] = r.finish;
                        out.id[i] = r.id;
                    }
                }
            }
        }
        out
    }

    fn view<'a>(k: &'a CameraIntrinsics, r: &'a Raster) -> SensorView<'a> {
        SensorView { k, depth_hxw_m: &r.depth, rgb_hxwx3: &r.rgb, finish_hxw: &r.finish }
    }

    /// Fill rate and robust disparity σ (px, for baseline `b`) over the pixels of instance `id`,
    /// away from the frame border.
    fn stats(truth: &Raster, out: &[f32], id: u32, b: f64) -> (f64, f64) {
        let (mut n, mut valid, mut errs) = (0usize, 0usize, Vec::new());
        for v in 8..H - 8 {
            for u in 8..W - 8 {
                let i = v * W + u;
                if truth.id[i] != id {
                    continue;
                }
                n += 1;
                if out[i] > 0.0 {
                    valid += 1;
                    let (z, r) = (f64::from(truth.depth[i]), f64::from(out[i]));
                    errs.push((F * b / r - F * b / z).abs());
                }
            }
        }
        errs.sort_by(f64::total_cmp);
        (valid as f64 / n.max(1) as f64, 1.4826 * errs.get(errs.len() / 2).copied().unwrap_or(f64::NAN))
    }

    #[test]
    fn stereo_fills_matte_surfaces_and_leaves_holes_where_a_d435_does() {
        let k = k();
        let rects = scene();
        let (left, right) = (raster(&rects, 0.0), raster(&rects, 0.05));
        let p = StereoParams { max_disparity_px: 24, ..Default::default() };
        let out = stereo(&view(&k, &left), &view(&k, &right), &p, 7);
        assert_eq!(out, stereo(&view(&k, &left), &view(&k, &right), &p, 7), "seeded");
        let (box_fill, box_sigma) = stats(&left, &out, 1, 0.05);
        let (wall_fill, wall_sigma) = stats(&left, &out, 0, 0.05);
        assert!(box_fill >= 0.9, "matte box at 0.97 m: fill {box_fill:.3}");
        assert!(wall_fill >= 0.85, "matte wall at 1.6 m: fill {wall_fill:.3}");
        // Intel's figure is 0.08 px; the model is held within a factor two of it.
        for s in [box_sigma, wall_sigma] {
            assert!((0.04..0.16).contains(&s), "robust disparity σ {s:.3} px");
        }
        let (dark, _) = stats(&left, &out, 2, 0.05);
        let (glass, _) = stats(&left, &out, 3, 0.05);
        let (metal, _) = stats(&left, &out, 4, 0.05);
        let (pole, _) = stats(&left, &out, 5, 0.05);
        assert!(glass < 0.3, "glass fill {glass:.3}");
        assert!(metal < 0.5, "metal plate facing the camera (highlight): fill {metal:.3}");
        assert!(dark < 0.5, "black (1 % reflectance) patch at 1.2 m: fill {dark:.3}");
        assert!(pole < 0.5, "a 2 px pole under a 9 px window: fill {pole:.3}");
        // The occlusion shadow: the wall just left of the box's left edge is hidden from the right
        // camera; left-right checking blanks it.
        let shadow_px = (F * 0.05 * (1.0 / 0.97 - 1.0 / 1.6)).floor() as usize;
        let box_left_u = (k.cx_px + F * -0.45 / 0.97).ceil() as usize;
        let (mut n, mut filled) = (0, 0);
        for v in 60..120 {
            for u in box_left_u - shadow_px + 1..box_left_u - 1 {
                n += 1;
                filled += usize::from(out[v * W + u] > 0.0);
            }
        }
        assert!((filled as f64) < 0.3 * n as f64, "occlusion shadow filled {filled} of {n}");
    }

    #[test]
    fn learned_stereo_is_dense_smoothly_wrong_and_loses_thin_structures() {
        let k = k();
        let rects = scene();
        let left = raster(&rects, 0.0);
        let p = LearnedStereoParams::default();
        let out = learned_stereo(&view(&k, &left), &left.id, &p, 3);
        assert_eq!(out, learned_stereo(&view(&k, &left), &left.id, &p, 3), "seeded");
        let (box_fill, box_sigma) = stats(&left, &out, 1, p.baseline_m);
        let (dark_fill, _) = stats(&left, &out, 2, p.baseline_m);
        assert!(box_fill == 1.0 && dark_fill == 1.0, "dense: {box_fill} {dark_fill}");
        assert!((0.08..0.4).contains(&box_sigma), "robust disparity σ {box_sigma:.3} px");
        // The pole takes the wall's depth.
        let pole: Vec<f32> = (0..W * H).filter(|&i| left.id[i] == 5).map(|i| out[i]).collect();
        let behind = pole.iter().filter(|&&z| (f64::from(z) - 1.6).abs() < 0.08).count();
        assert!(behind * 2 > pole.len(), "{behind} of {} pole pixels at the wall", pole.len());
        // Flying pixels between the box (0.97 m) and the wall (1.6 m) along the box's edges.
        let flying =
            (0..W * H).filter(|&i| left.id[i] <= 1 && (1.1..1.5).contains(&f64::from(out[i]))).count();
        assert!(flying > 100, "{flying} flying pixels at the box's edges");
        // Glass sits between its own depth and the wall's.
        let glass: Vec<f64> = (0..W * H).filter(|&i| left.id[i] == 3).map(|i| f64::from(out[i])).collect();
        let mean = glass.iter().sum::<f64>() / glass.len() as f64;
        assert!(mean > 1.25 && mean < 1.55, "glass at 1.2 m in front of a wall at 1.6 m reads {mean:.3} m");
    }

    #[test]
    fn kinect_noise_grows_with_depth_and_is_seeded() {
        let k = k();
        let noise_at = |z: f64| {
            let rects = [Rect {
                x: [-10.0, 10.0],
                y: [-10.0, 10.0],
                z_m: z,
                grey: 160,
                finish: Finish::Matte,
                id: 1,
            }];
            let r = raster(&rects, 0.0);
            let out = kinect(&view(&k, &r), &KinectParams::default(), 1);
            let v: Vec<f64> = out.iter().filter(|&&x| x > 0.0).map(|&x| f64::from(x) - z).collect();
            assert!(v.len() as f64 > 0.95 * (W * H) as f64, "a matte wall fills");
            (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt()
        };
        // Nguyen et al.: σ_z = 1.2 mm + 1.9 mm · (z − 0.4)², then quantised to 1/8 px of disparity
        // (a step of z² / (8 f B), which at this low focal length dominates: the RMS of a rounded
        // value stays under half a step and over a fifth of the noise).
        let mut last = 0.0;
        for z in [0.8, 2.0, 3.0, 3.8] {
            let sigma = noise_at(z);
            let nguyen = 0.0012 + 0.0019 * (z - 0.4f64).powi(2);
            let step = z * z / (8.0 * F * 0.075);
            assert!(
                sigma > 0.2 * nguyen && sigma < (nguyen * nguyen + step * step / 4.0).sqrt() * 1.5,
                "σ at {z} m: {sigma:.4} (noise {nguyen:.4}, step {step:.4})"
            );
            assert!(sigma > last, "σ grows with depth: {sigma:.4} at {z} m after {last:.4}");
            last = sigma;
        }
        let rects = scene();
        let r = raster(&rects, 0.0);
        let a = kinect(&view(&k, &r), &KinectParams::default(), 9);
        assert_eq!(a, kinect(&view(&k, &r), &KinectParams::default(), 9));
        let (glass, _) = stats(&r, &a, 3, 0.075);
        assert!(glass < 0.3, "glass fill {glass:.3}");
    }
}

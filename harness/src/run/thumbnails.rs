//! The report's thumbnails of every view: RGB with the true (green) and predicted (red) boxes, the
//! depth the predictor saw, and the instance mask, each downscaled 4× and written beside the scene's
//! result as `<view>_thumb.png`, `<view>_depth_thumb.png` and `<view>_mask_thumb.png`. The writer is
//! a [`ViewSink`]; [`read`] lists them back for the HTML report (of this run, or of a merge).

use crate::run::observe::MIN_VISIB_FRACT;
use crate::run::sink::{ViewFrame, ViewSink};
use posebench_core::{CameraIntrinsics, Pose};
use std::path::{Path, PathBuf};

/// The three pictures of a view, by file-name suffix, in the report's order.
pub const KINDS: [&str; 3] = ["thumb", "depth_thumb", "mask_thumb"];

/// One view's thumbnails: scene, camera, and PNGs of RGB (with boxes), depth and mask.
pub type Thumbnail = (String, String, Vec<Vec<u8>>);

/// The file of one picture of a view, in its scene's folder.
pub fn file_name(view: &str, kind: &str) -> String {
    format!("{view}_{kind}.png")
}

/// Writes each view's thumbnails into `<out>/scenes/<scene_id>/`.
pub struct ThumbnailWriter {
    out: PathBuf,
}

impl ThumbnailWriter {
    /// A writer into the run folder `out`.
    pub fn new(out: &Path) -> Self {
        ThumbnailWriter { out: out.to_owned() }
    }
}

impl ViewSink for ThumbnailWriter {
    /// A sequence's first and last frames only (the report stays small; the recording has every
    /// frame).
    fn view(&mut self, f: &ViewFrame<'_>) -> Result<(), String> {
        if f.sequence.is_some_and(|s| s.frame_index != 0 && s.frame_index + 1 != s.frames) {
            return Ok(());
        }
        let v = f.view;
        let (w, h) = (v.view.width as usize, v.view.height as usize);
        let mut picture = v.view.rgb_hxwx3.clone();
        for o in &f.scene.objects {
            if v.view.visib_fract.get(&o.instance_id).copied().unwrap_or(0.0) >= MIN_VISIB_FRACT
                && let Some((p, sz)) = f.truth.get(&o.instance_id)
            {
                draw_box(&mut picture, &v.camera.intrinsics, p, sz, [40, 220, 60]);
            }
        }
        for e in &f.predictions {
            draw_box(&mut picture, &v.camera.intrinsics, &e.camera_from_object, &e.size_m, [230, 40, 40]);
        }
        let depth_rgb = depth_picture(&f.observation.depth_hxw_m);
        let mask_rgb = mask_picture(&v.view.instance_hxw);
        let dir = self.out.join("scenes").join(&f.scene.scene_id);
        let mut failed = Vec::new();
        for (kind, img) in KINDS.iter().zip([&picture, &depth_rgb, &mask_rgb]) {
            let (small, sw, sh) = downscale(img, w, h, 4);
            let file = dir.join(file_name(&v.camera.name, kind));
            let written = crate::images::rgb_png_bytes(sw as u32, sh as u32, &small)
                .map_err(|e| e.to_string())
                .and_then(|bytes| crate::fsutil::write_atomic(&file, &bytes).map_err(|e| e.to_string()));
            if let Err(e) = written {
                failed.push(format!("{}: cannot write: {e}", file.display()));
            }
        }
        if failed.is_empty() { Ok(()) } else { Err(failed.join("; ")) }
    }
}

/// The thumbnails of the given scenes of a run folder, view by view in file-name order (a view
/// without its RGB thumbnail is left out; a missing depth or mask picture is skipped).
pub fn read(out: &Path, scene_ids: &[String]) -> Vec<Thumbnail> {
    let rgb_suffix = format!("_{}.png", KINDS[0]);
    let mut thumbnails = Vec::new();
    for id in scene_ids {
        let dir = out.join("scenes").join(id);
        let mut views: Vec<String> = std::fs::read_dir(&dir)
            .map(|d| {
                d.filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
                    .filter(|n| {
                        n.ends_with(&rgb_suffix)
                            && !KINDS[1..].iter().any(|k| n.ends_with(&format!("_{k}.png")))
                    })
                    .map(|n| n.trim_end_matches(&rgb_suffix).to_owned())
                    .collect()
            })
            .unwrap_or_default();
        views.sort_by(|a, b| file_name(a, KINDS[0]).cmp(&file_name(b, KINDS[0])));
        for view in views {
            let pngs: Vec<Vec<u8>> = KINDS
                .iter()
                .filter_map(|kind| std::fs::read(dir.join(file_name(&view, kind))).ok())
                .collect();
            thumbnails.push((id.clone(), view, pngs));
        }
    }
    thumbnails
}

/// Draws the 12 edges of a box into an RGB8 image.
pub fn draw_box(
    rgb: &mut [u8],
    k: &CameraIntrinsics,
    camera_from_object: &Pose,
    size_m: &nalgebra::Vector3<f64>,
    color: [u8; 3],
) {
    let (w, h) = (k.width_px as i64, k.height_px as i64);
    let h2 = size_m / 2.0;
    let corner = |i: usize| {
        let s = |b: usize| if i & b != 0 { 1.0 } else { -1.0 };
        let p = nalgebra::Point3::new(s(1) * h2.x, s(2) * h2.y, s(4) * h2.z);
        k.project(&camera_from_object.transform_point(&p))
    };
    let corners: Vec<Option<nalgebra::Point2<f64>>> = (0..8).map(corner).collect();
    for a in 0..8usize {
        for bit in [1usize, 2, 4] {
            let b = a | bit;
            if b == a {
                continue;
            }
            let (Some(p), Some(q)) = (corners[a], corners[b]) else { continue };
            let steps = ((q - p).norm().ceil() as usize).clamp(1, 4000);
            for t in 0..=steps {
                let x = p + (q - p) * (t as f64 / steps as f64);
                for (dx, dy) in [(0, 0), (1, 0), (0, 1)] {
                    let (u, v) = (x.x.round() as i64 + dx, x.y.round() as i64 + dy);
                    if u >= 0 && v >= 0 && u < w && v < h {
                        let i = 3 * (v * w + u) as usize;
                        rgb[i..i + 3].copy_from_slice(&color);
                    }
                }
            }
        }
    }
}

/// Depth as a grey picture: near bright, far dark, no data black (range from the 2nd to the 98th
/// percentile of the valid depths).
pub fn depth_picture(depth_m: &[f32]) -> Vec<u8> {
    let mut valid: Vec<f32> = depth_m.iter().copied().filter(|d| *d > 0.0).collect();
    valid.sort_by(f32::total_cmp);
    let (lo, hi) =
        if valid.is_empty() { (0.0, 1.0) } else { (valid[valid.len() / 50], valid[valid.len() * 49 / 50]) };
    depth_m
        .iter()
        .flat_map(|&d| {
            let g = if d > 0.0 {
                (255.0 * (1.0 - ((d - lo) / (hi - lo).max(1e-6)).clamp(0.0, 1.0)) * 0.85 + 30.0) as u8
            } else {
                0
            };
            [g, g, g]
        })
        .collect()
}

/// Instance ids as colours (0 black), a fixed colour per id.
pub fn mask_picture(ids: &[u32]) -> Vec<u8> {
    ids.iter()
        .flat_map(|&i| {
            if i == 0 {
                [0, 0, 0]
            } else {
                let h = i.wrapping_mul(2_654_435_761);
                [(h >> 24) as u8 | 0x40, (h >> 16) as u8 | 0x40, (h >> 8) as u8 | 0x40]
            }
        })
        .collect()
}

/// Downscales an RGB8 image by an integer factor (box filter).
pub fn downscale(rgb: &[u8], w: usize, h: usize, f: usize) -> (Vec<u8>, usize, usize) {
    let (ow, oh) = (w / f, h / f);
    let mut out = vec![0u8; ow * oh * 3];
    for y in 0..oh {
        for x in 0..ow {
            for c in 0..3 {
                let mut sum = 0u32;
                for dy in 0..f {
                    for dx in 0..f {
                        sum += u32::from(rgb[3 * ((y * f + dy) * w + x * f + dx) + c]);
                    }
                }
                out[3 * (y * ow + x) + c] = (sum / (f * f) as u32) as u8;
            }
        }
    }
    (out, ow, oh)
}

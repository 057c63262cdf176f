//! The RGB camera: resolution and intrinsics of a common RGB-D camera, and what its colour sensor
//! adds to a perfect render (exposure error, shot and read noise, slight defocus or motion blur),
//! seeded per view.
//!
//! Intrinsics are the typical factory values of an Intel RealSense D435's colour stream (OV2740
//! sensor, about 69° × 42° at 16:9): 640×480 fx = fy = 615 px, 1280×720 fx = fy = 922.5 px, the
//! principal point at the image centre (OpenCV convention: pixel centres at integers). Units differ
//! in their calibration by a few pixels; posebench uses one nominal camera.

use posebench_core::CameraIntrinsics;
use posebench_core::rng::Rng;
use rayon::prelude::*;

/// The RGB stream's resolution.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Resolution {
    /// 640 × 480 (the benchmark's default).
    #[default]
    #[serde(rename = "640x480")]
    Vga,
    /// 1280 × 720.
    #[serde(rename = "1280x720")]
    Hd,
}

impl Resolution {
    /// The nominal D435 colour intrinsics at this resolution.
    pub fn intrinsics(self) -> CameraIntrinsics {
        match self {
            Resolution::Vga => CameraIntrinsics {
                width_px: 640,
                height_px: 480,
                fx_px: 615.0,
                fy_px: 615.0,
                cx_px: 319.5,
                cy_px: 239.5,
            },
            Resolution::Hd => CameraIntrinsics {
                width_px: 1280,
                height_px: 720,
                fx_px: 922.5,
                fy_px: 922.5,
                cx_px: 639.5,
                cy_px: 359.5,
            },
        }
    }

    /// `640x480` or `1280x720`.
    pub fn name(self) -> &'static str {
        match self {
            Resolution::Vga => "640x480",
            Resolution::Hd => "1280x720",
        }
    }

    /// Parses `640x480` or `1280x720`.
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "640x480" => Some(Resolution::Vga),
            "1280x720" => Some(Resolution::Hd),
            _ => None,
        }
    }
}

/// The colour sensor's departures from a perfect render. Values are fractions of full scale (255).
/// Defaults: auto exposure off by σ 0.25 EV (clamped to ±0.75), shot noise 0.012 at full scale
/// (σ grows with the square root of the signal), read noise 0.004, and in 30 % of views a blur of
/// σ 0.4–0.9 px (slight defocus or motion). Modest on purpose: a D435 colour image at indoor light.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbCamera {
    /// Standard deviation of the exposure error, EV.
    pub exposure_ev_sd: f64,
    /// Shot noise σ at full scale (σ(x) = shot · √x, x in 0–1).
    pub shot_noise: f64,
    /// Read noise σ.
    pub read_noise: f64,
    /// Probability that a view is blurred.
    pub blur_chance: f64,
    /// Range of the blur's Gaussian σ, px.
    pub blur_sigma_px: [f64; 2],
}

impl Default for RgbCamera {
    fn default() -> Self {
        RgbCamera {
            exposure_ev_sd: 0.25,
            shot_noise: 0.012,
            read_noise: 0.004,
            blur_chance: 0.3,
            blur_sigma_px: [0.4, 0.9],
        }
    }
}

/// What the camera did to one view (for reports and tests).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exposure {
    /// Exposure error, EV.
    pub ev: f64,
    /// Blur σ, px (0: sharp).
    pub blur_sigma_px: f64,
}

impl RgbCamera {
    /// Applies the camera to a row-major RGB8 image in place, seeded by `seed`.
    pub fn apply(&self, rgb: &mut [u8], width: usize, height: usize, seed: u64) -> Exposure {
        let mut rng = Rng::new(seed);
        let ev = (rng.gauss() * self.exposure_ev_sd).clamp(-0.75, 0.75);
        let blur = if rng.chance(self.blur_chance) {
            rng.range(self.blur_sigma_px[0], self.blur_sigma_px[1])
        } else {
            0.0
        };
        if blur > 0.0 {
            blur_rgb(rgb, width, height, blur);
        }
        let gain = 2f64.powf(ev);
        // Per input level: the exposed signal and its noise σ, in 0–255.
        let mut mean = [0f32; 256];
        let mut sigma = [0f32; 256];
        for v in 0..256 {
            let x = (v as f64 / 255.0 * gain).min(1.0);
            mean[v] = (x * 255.0) as f32;
            sigma[v] = ((self.read_noise.powi(2) + self.shot_noise.powi(2) * x).sqrt() * 255.0) as f32;
        }
        // Noise: rows in parallel, each from its own stream (the same image for any thread count);
        // five Gaussian values per 64-bit draw, from a 4 096-entry table of normal quantiles.
        let table = gauss_table();
        let row_seed = rng.next_u64();
        rgb.par_chunks_mut((width * 3).max(1)).enumerate().for_each(|(y, row)| {
            let mut r = Rng::new(row_seed ^ (y as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
            for five in row.chunks_mut(5) {
                let bits = r.next_u64();
                for (j, px) in five.iter_mut().enumerate() {
                    let g = table[((bits >> (12 * j)) & 0xfff) as usize];
                    let v = usize::from(*px);
                    *px = to_u8(mean[v] + g * sigma[v]);
                }
            }
        });
        Exposure { ev, blur_sigma_px: blur }
    }
}

/// The nearest 8-bit value (halves up), saturating at 0 and 255; without a call to `roundf`.
#[inline]
fn to_u8(x: f32) -> u8 {
    // `as` saturates, and NaN becomes 0.
    (x.max(0.0) + 0.5) as u8
}

/// Standard normal quantiles at (i + ½) / 4 096 (Acklam's rational approximation, |error| < 1.2e-9
/// relative), built once.
fn gauss_table() -> &'static [f32; 4096] {
    static TABLE: std::sync::OnceLock<[f32; 4096]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = [0f32; 4096];
        for (i, v) in t.iter_mut().enumerate() {
            *v = normal_quantile((i as f64 + 0.5) / 4096.0) as f32;
        }
        t
    })
}

/// The standard normal quantile function (Peter Acklam's algorithm).
fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383_577_518_672_69e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// A separable Gaussian blur of σ px (kernel radius ⌈2.5σ⌉), edges clamped; rows in parallel. Each
/// output is the taps' sum in kernel order (the same arithmetic whatever the thread count), and
/// each pass adds one tap to a whole row at a time (vectorised).
fn blur_rgb(rgb: &mut [u8], w: usize, h: usize, sigma: f64) {
    let r = (2.5 * sigma).ceil() as isize;
    let raw: Vec<f32> = (-r..=r).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32).collect();
    let norm: f32 = raw.iter().sum();
    let kernel: Vec<f32> = raw.iter().map(|k| k / norm).collect();
    let clamp = |v: isize, n: usize| v.clamp(0, n as isize - 1) as usize;
    let stride = w * 3;
    // Along x: tap k reads the row shifted by k − r pixels, its ends repeated.
    let mut tmp = vec![0f32; rgb.len()];
    tmp.par_chunks_mut(stride).zip(rgb.par_chunks(stride)).for_each(|(acc, src)| {
        let padded: Vec<f32> = (-r..w as isize + r)
            .flat_map(|x| {
                let at = clamp(x, w) * 3;
                [f32::from(src[at]), f32::from(src[at + 1]), f32::from(src[at + 2])]
            })
            .collect();
        for (k, wgt) in kernel.iter().enumerate() {
            for (a, v) in acc.iter_mut().zip(&padded[k * 3..k * 3 + stride]) {
                *a += wgt * v;
            }
        }
    });
    // Along y: output row y from the clamped rows around it.
    rgb.par_chunks_mut(stride).enumerate().for_each(|(y, row)| {
        let mut acc = vec![0f32; stride];
        for (k, wgt) in kernel.iter().enumerate() {
            let src = &tmp[clamp(y as isize + k as isize - r, h) * stride..][..stride];
            for (a, v) in acc.iter_mut().zip(src) {
                *a += wgt * v;
            }
        }
        for (out, a) in row.iter_mut().zip(&acc) {
            *out = to_u8(*a);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_has_the_stated_size_exposure_varies_and_a_seed_repeats() {
        let (w, h) = (64, 48);
        let flat = vec![128u8; w * h * 3];
        let cam = RgbCamera { blur_chance: 0.0, exposure_ev_sd: 0.0, ..Default::default() };
        let mut a = flat.clone();
        cam.apply(&mut a, w, h, 7);
        let mean = a.iter().map(|&v| f64::from(v)).sum::<f64>() / a.len() as f64;
        let sd = (a.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
        let want = (0.004f64.powi(2) + 0.012f64.powi(2) * 128.0 / 255.0).sqrt() * 255.0;
        assert!((mean - 128.0).abs() < 0.3, "mean {mean}");
        assert!((sd - want).abs() < 0.15 * want, "sd {sd} want {want}");
        let mut b = flat.clone();
        cam.apply(&mut b, w, h, 7);
        assert_eq!(a, b);
        let evs: Vec<f64> =
            (0..200).map(|s| RgbCamera::default().apply(&mut flat.clone(), w, h, s).ev).collect();
        let ev_sd = (evs.iter().map(|e| e * e).sum::<f64>() / 200.0).sqrt();
        assert!((ev_sd - 0.25).abs() < 0.05, "exposure sd {ev_sd}");
        let blurred = evs.len()
            - (0..200)
                .filter(|&s| RgbCamera::default().apply(&mut flat.clone(), w, h, s).blur_sigma_px == 0.0)
                .count();
        assert!((40..=80).contains(&blurred), "{blurred} of 200 blurred");
    }

    #[test]
    fn the_gaussian_table_is_standard_normal() {
        let t = gauss_table();
        let mean = t.iter().map(|&v| f64::from(v)).sum::<f64>() / 4096.0;
        let var = t.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>() / 4096.0;
        assert!(mean.abs() < 1e-6 && (var - 1.0).abs() < 0.01, "mean {mean} var {var}");
        assert!((normal_quantile(0.975) - 1.959964).abs() < 1e-5);
    }

    #[test]
    fn a_blur_softens_an_edge_and_keeps_flat_regions() {
        let (w, h) = (16, 4);
        let mut img: Vec<u8> =
            (0..w * h).flat_map(|i| if i % w < 8 { [0u8; 3] } else { [200u8; 3] }).collect();
        blur_rgb(&mut img, w, h, 0.8);
        let at = |x: usize| img[(w + x) * 3];
        assert_eq!(at(0), 0);
        assert_eq!(at(15), 200);
        assert!(at(7) > 10 && at(7) < 100 && at(8) > 100 && at(8) < 190, "{} {}", at(7), at(8));
    }
}

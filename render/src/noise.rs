//! Seeded noise shared by the sensor and segmenter models.

use posebench_core::rng::Rng;

/// A smooth random field: Gaussian values on a grid every `cell` px, interpolated bilinearly and
/// rescaled to an RMS of `sigma` (interpolation lowers the variance between grid points).
pub(crate) fn smooth_field(w: usize, h: usize, cell: usize, sigma: f64, rng: &mut Rng) -> Vec<f64> {
    let cell = cell.max(1);
    let (gw, gh) = (w / cell + 2, h / cell + 2);
    let grid: Vec<f64> = (0..gw * gh).map(|_| rng.gauss()).collect();
    let mut out = vec![0.0; w * h];
    for v in 0..h {
        for u in 0..w {
            let (x, y) = (u as f64 / cell as f64, v as f64 / cell as f64);
            let (x0, y0) = (x.floor() as usize, y.floor() as usize);
            let (fx, fy) = (x - x0 as f64, y - y0 as f64);
            let g = |i: usize, j: usize| grid[j.min(gh - 1) * gw + i.min(gw - 1)];
            let top = g(x0, y0) * (1.0 - fx) + g(x0 + 1, y0) * fx;
            let bottom = g(x0, y0 + 1) * (1.0 - fx) + g(x0 + 1, y0 + 1) * fx;
            out[v * w + u] = top * (1.0 - fy) + bottom * fy;
        }
    }
    let var = out.iter().map(|x| x * x).sum::<f64>() / out.len().max(1) as f64;
    let scale = if var > 0.0 { sigma / var.sqrt() } else { 0.0 };
    out.iter_mut().for_each(|x| *x *= scale);
    out
}

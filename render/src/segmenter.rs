//! Segmenter models: what mask the pose network gets for each object.
//!
//! - `perfect`: the renderer's visible mask of each instance.
//! - `degraded` ([`DegradedParams`]): objects whose visible fraction is under a threshold are missed
//!   (open-vocabulary segmenters lose small, heavily occluded objects); touching instances are merged
//!   with a probability (the merged mask is reported under the larger instance's id, the other is
//!   missed); masks are eroded (k > 0) or dilated (k < 0) by |k| pixels. All seeded.

use posebench_core::rng::Rng;
use std::collections::BTreeMap;

/// Degraded-segmenter parameters. `Default`: erode 1 px, miss below 15 % visible, merge 25 %.
#[derive(Clone, Debug, PartialEq)]
pub struct DegradedParams {
    /// Erosion (positive) or dilation (negative), px. Default 1.
    pub erode_px: i32,
    /// Visible fraction under which an object is missed. Default 0.15.
    pub min_visib_fract: f64,
    /// Probability that two touching instances are merged. Default 0.25.
    pub merge_probability: f64,
}

impl Default for DegradedParams {
    fn default() -> Self {
        DegradedParams { erode_px: 1, min_visib_fract: 0.15, merge_probability: 0.25 }
    }
}

/// The segmenter model.
#[derive(Clone, Debug, PartialEq)]
pub enum SegmenterModel {
    /// Visible masks as rendered.
    Perfect,
    /// Degraded as documented.
    Degraded(DegradedParams),
}

/// Per-instance masks (row-major H×W) for the instances the segmenter found.
pub type Masks = BTreeMap<u32, Vec<bool>>;

/// Runs the segmenter on an instance image.
pub fn segment(
    instance_hxw: &[u32],
    w: usize,
    h: usize,
    visib_fract: &BTreeMap<u32, f64>,
    model: &SegmenterModel,
    seed: u64,
) -> Masks {
    let mut masks: Masks = BTreeMap::new();
    for (i, &id) in instance_hxw.iter().enumerate() {
        if id != 0 {
            masks.entry(id).or_insert_with(|| vec![false; w * h])[i] = true;
        }
    }
    let SegmenterModel::Degraded(p) = model else { return masks };
    let mut rng = Rng::for_stage(seed, 0, "segmenter");
    masks.retain(|id, _| visib_fract.get(id).copied().unwrap_or(1.0) >= p.min_visib_fract);
    // Touching pairs (4-neighbourhood), in a fixed order.
    let mut touching = std::collections::BTreeSet::new();
    for v in 0..h {
        for u in 0..w {
            let a = instance_hxw[v * w + u];
            for (du, dv) in [(1, 0), (0, 1)] {
                if u + du < w && v + dv < h {
                    let b = instance_hxw[(v + dv) * w + u + du];
                    if a != 0 && b != 0 && a != b {
                        touching.insert((a.min(b), a.max(b)));
                    }
                }
            }
        }
    }
    for (a, b) in touching {
        if !rng.chance(p.merge_probability) || !masks.contains_key(&a) || !masks.contains_key(&b) {
            continue;
        }
        let count = |m: &Vec<bool>| m.iter().filter(|&&x| x).count();
        let (keep, drop) = if count(&masks[&a]) >= count(&masks[&b]) { (a, b) } else { (b, a) };
        let Some(dropped) = masks.remove(&drop) else { continue };
        if let Some(kept) = masks.get_mut(&keep) {
            for (k, d) in kept.iter_mut().zip(dropped) {
                *k |= d;
            }
        }
    }
    for m in masks.values_mut() {
        *m = morph(m, w, h, p.erode_px);
    }
    masks.retain(|_, m| m.iter().any(|&x| x));
    masks
}

/// Erodes (k > 0) or dilates (k < 0) a mask by |k| pixels (square structuring element).
pub fn morph(mask: &[bool], w: usize, h: usize, k: i32) -> Vec<bool> {
    let r = k.unsigned_abs() as isize;
    if r == 0 {
        return mask.to_vec();
    }
    let erode = k > 0;
    let mut out = vec![false; w * h];
    for v in 0..h as isize {
        for u in 0..w as isize {
            let mut all = true;
            let mut any = false;
            for dv in -r..=r {
                for du in -r..=r {
                    let (x, y) = (u + du, v + dv);
                    let inside = x >= 0
                        && y >= 0
                        && x < w as isize
                        && y < h as isize
                        && mask[y as usize * w + x as usize];
                    all &= inside;
                    any |= inside;
                }
            }
            out[v as usize * w + u as usize] = if erode { all } else { any };
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degraded_misses_merges_and_erodes() {
        let (w, h) = (10, 4);
        let mut ids = vec![0u32; w * h];
        for v in 0..4 {
            for u in 0..4 {
                ids[v * w + u] = 1;
                ids[v * w + u + 4] = 2;
            }
        }
        ids[9] = 3;
        let vis: BTreeMap<u32, f64> = [(1, 1.0), (2, 1.0), (3, 0.05)].into();
        let perfect = segment(&ids, w, h, &vis, &SegmenterModel::Perfect, 0);
        assert_eq!(perfect.len(), 3);
        let p = DegradedParams { erode_px: 0, min_visib_fract: 0.1, merge_probability: 1.0 };
        let deg = segment(&ids, w, h, &vis, &SegmenterModel::Degraded(p), 0);
        assert_eq!(deg.len(), 1, "3 missed, 1 and 2 merged");
        assert_eq!(deg.values().next().unwrap().iter().filter(|&&x| x).count(), 32);
        let eroded = morph(&perfect[&1], w, h, 1);
        assert_eq!(eroded.iter().filter(|&&x| x).count(), 4, "a 4×4 square at the border erodes to 2×2");
    }
}

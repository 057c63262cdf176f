//! Segmenter models: what mask the pose network gets for each object.
//!
//! - `perfect`: the renderer's visible mask of each instance.
//! - `degraded` ([`DegradedParams`]): an open-vocabulary detector and promptable segmenter
//!   (Grounding DINO + SAM, the paper's front end) as seen from its errors. Objects are missed more
//!   the smaller and the more occluded they are; touching instances are merged, far more often when
//!   they look alike (same category: stacked parcels, a row of cans); mask boundaries wander by a
//!   smooth offset of about a pixel and a half, a little inside on average. All seeded.
//!
//! Where the numbers come from: the size classes are COCO's (small under 32² px, large over 96²,
//! at a resolution close to these 640×480 views), and the recall by class follows the shape that
//! strong detectors show on COCO (average recall of small objects well under that of large ones);
//! the particular rates, the merge rates and the boundary jitter are assumptions, chosen to give a
//! mean mask IoU to ground truth of about 0.8 on found objects, the order of what box-prompted SAM
//! reaches on COCO. `reports/sensors.md` measures the IoU distribution on zero-shot-20's views.

use posebench_core::rng::Rng;
use std::collections::BTreeMap;

/// Degraded-segmenter parameters. `Default` as in the module docs.
#[derive(Clone, Debug, PartialEq)]
pub struct DegradedParams {
    /// Visible fraction under which an object is always missed. Default 0.1.
    pub min_visib_fract: f64,
    /// Miss probability by visible area: small (< 32² px), medium, large (> 96² px).
    /// Default 0.3, 0.08, 0.03.
    pub miss_by_size: [f64; 3],
    /// Extra miss probability of an object under 30 % visible. Default 0.25.
    pub miss_occluded: f64,
    /// Probability that two touching instances of one category are merged. Default 0.2.
    pub merge_same: f64,
    /// Probability that two touching instances of different categories are merged. Default 0.03.
    pub merge_other: f64,
    /// σ of the smooth boundary offset, px. Default 1.5.
    pub boundary_sigma_px: f64,
    /// Mean boundary offset, px (positive: the mask shrinks). Default 0.5.
    pub boundary_bias_px: f64,
    /// Correlation length of the boundary offset, px. Default 12.
    pub boundary_cell_px: usize,
}

impl Default for DegradedParams {
    fn default() -> Self {
        DegradedParams {
            min_visib_fract: 0.1,
            miss_by_size: [0.3, 0.08, 0.03],
            miss_occluded: 0.25,
            merge_same: 0.2,
            merge_other: 0.03,
            boundary_sigma_px: 1.5,
            boundary_bias_px: 0.5,
            boundary_cell_px: 12,
        }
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

/// Runs the segmenter on an instance image. `category` names each instance's category (touching
/// objects of one category are merged more often); an instance missing from it counts as unique.
pub fn segment(
    instance_hxw: &[u32],
    w: usize,
    h: usize,
    visib_fract: &BTreeMap<u32, f64>,
    category: &BTreeMap<u32, String>,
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
    let count = |m: &Vec<bool>| m.iter().filter(|&&x| x).count();
    // Misses, in id order (one draw per instance whatever happens, so the draws stay aligned).
    let ids: Vec<u32> = masks.keys().copied().collect();
    for id in ids {
        let roll = rng.unit();
        let visib = visib_fract.get(&id).copied().unwrap_or(1.0);
        let area = count(&masks[&id]);
        let size_class = if area < 32 * 32 {
            0
        } else if area <= 96 * 96 {
            1
        } else {
            2
        };
        let mut miss = p.miss_by_size[size_class];
        if visib < 0.3 {
            miss = 1.0 - (1.0 - miss) * (1.0 - p.miss_occluded);
        }
        if visib < p.min_visib_fract || roll < miss {
            masks.remove(&id);
        }
    }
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
        let alike = matches!((category.get(&a), category.get(&b)), (Some(x), Some(y)) if x == y);
        let pm = if alike { p.merge_same } else { p.merge_other };
        if !rng.chance(pm) || !masks.contains_key(&a) || !masks.contains_key(&b) {
            continue;
        }
        let (keep, drop) = if count(&masks[&a]) >= count(&masks[&b]) { (a, b) } else { (b, a) };
        let Some(dropped) = masks.remove(&drop) else { continue };
        if let Some(kept) = masks.get_mut(&keep) {
            for (k, d) in kept.iter_mut().zip(dropped) {
                *k |= d;
            }
        }
    }
    for (id, m) in masks.iter_mut() {
        let mut r = Rng::for_stage(seed, u64::from(*id), "segmenter-boundary");
        *m = wander(m, w, h, p, &mut r);
    }
    masks.retain(|_, m| m.iter().any(|&x| x));
    masks
}

/// Moves a mask's boundary by a smooth random offset (σ, mean and correlation length from `p`):
/// a pixel is kept when its signed distance to the boundary exceeds the local offset.
fn wander(mask: &[bool], w: usize, h: usize, p: &DegradedParams, rng: &mut Rng) -> Vec<bool> {
    let reach = (p.boundary_bias_px.abs() + 3.0 * p.boundary_sigma_px).ceil() as usize + 1;
    let (mut u0, mut v0, mut u1, mut v1) = (w, h, 0, 0);
    for (i, _) in mask.iter().enumerate().filter(|(_, x)| **x) {
        let (u, v) = (i % w, i / w);
        (u0, v0, u1, v1) = (u0.min(u), v0.min(v), u1.max(u), v1.max(v));
    }
    if u0 > u1 {
        return mask.to_vec();
    }
    let (bu0, bv0) = (u0.saturating_sub(reach), v0.saturating_sub(reach));
    let (bu1, bv1) = ((u1 + reach).min(w - 1), (v1 + reach).min(h - 1));
    let (bw, bh) = (bu1 - bu0 + 1, bv1 - bv0 + 1);
    // Smooth offset field over the box.
    let field = crate::noise::smooth_field(bw, bh, p.boundary_cell_px, p.boundary_sigma_px, rng);
    let offset = |x: usize, y: usize| p.boundary_bias_px + field[y * bw + x];
    let r = reach as isize;
    let mut out = mask.to_vec();
    for y in 0..bh {
        for x in 0..bw {
            let (u, v) = (bu0 + x, bv0 + y);
            let inside = mask[v * w + u];
            // Distance to the nearest pixel of the other side, searched within `reach`.
            let mut best = f64::INFINITY;
            for dv in -r..=r {
                for du in -r..=r {
                    let (uu, vv) = (u as isize + du, v as isize + dv);
                    // Outside the image is neither side: the frame edge is not a boundary.
                    let other = uu >= 0
                        && vv >= 0
                        && uu < w as isize
                        && vv < h as isize
                        && mask[vv as usize * w + uu as usize] != inside;
                    if other {
                        best = best.min(((du * du + dv * dv) as f64).sqrt());
                    }
                }
            }
            if !best.is_finite() {
                continue;
            }
            // Signed distance to the boundary (between pixel centres): + inside, − outside.
            let signed = if inside { best - 0.5 } else { 0.5 - best };
            out[v * w + u] = signed > offset(x, y);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degraded_misses_and_merges() {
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
        let cats: BTreeMap<u32, String> = [(1, "can".into()), (2, "can".into()), (3, "jar".into())].into();
        let perfect = segment(&ids, w, h, &vis, &cats, &SegmenterModel::Perfect, 0);
        assert_eq!(perfect.len(), 3);
        let p = DegradedParams {
            miss_by_size: [0.0; 3],
            merge_same: 1.0,
            boundary_sigma_px: 0.0,
            boundary_bias_px: 0.0,
            ..DegradedParams::default()
        };
        let deg = segment(&ids, w, h, &vis, &cats, &SegmenterModel::Degraded(p), 0);
        assert_eq!(deg.len(), 1, "3 missed, 1 and 2 merged");
        assert_eq!(deg.values().next().unwrap().iter().filter(|&&x| x).count(), 32);
    }

    #[test]
    fn degraded_masks_match_their_calibration_on_a_canonical_view() {
        // A row of 60×60 px squares (medium objects, 3 600 px) and of 20×20 px squares (small),
        // none touching, seen by 200 seeds.
        let (w, h) = (640, 200);
        let mut ids = vec![0u32; w * h];
        let mut id = 0;
        for (size, top) in [(60usize, 20usize), (20, 120)] {
            for left in (10..w - size).step_by(size + 20) {
                id += 1;
                for v in top..top + size {
                    for u in left..left + size {
                        ids[v * w + u] = id;
                    }
                }
            }
        }
        let medium: Vec<u32> =
            (1..=id).filter(|i| ids.iter().filter(|&&x| x == *i).count() == 3600).collect();
        let vis: BTreeMap<u32, f64> = (1..=id).map(|i| (i, 1.0)).collect();
        let model = SegmenterModel::Degraded(DegradedParams::default());
        let (mut ious, mut medium_missed, mut small_missed, mut n_medium, mut n_small) =
            (Vec::new(), 0, 0, 0, 0);
        for seed in 0..200 {
            let masks = segment(&ids, w, h, &vis, &BTreeMap::new(), &model, seed);
            for i in 1..=id {
                let is_medium = medium.contains(&i);
                if is_medium {
                    n_medium += 1
                } else {
                    n_small += 1
                }
                match masks.get(&i) {
                    None if is_medium => medium_missed += 1,
                    None => small_missed += 1,
                    Some(m) if is_medium => {
                        let inter = ids.iter().zip(m).filter(|(t, p)| **t == i && **p).count();
                        let union = ids.iter().zip(m).filter(|(t, p)| **t == i || **p).count();
                        ious.push(inter as f64 / union as f64);
                    }
                    Some(_) => {}
                }
            }
        }
        let mean = ious.iter().sum::<f64>() / ious.len() as f64;
        // A boundary that wanders by σ 1.5 px, 0.5 px inside on average: IoU ≈ 0.9 on a 60 px square.
        assert!((0.85..0.95).contains(&mean), "mean IoU of found medium squares {mean:.3}");
        let rate = |m: usize, n: usize| m as f64 / n as f64;
        assert!(
            (rate(medium_missed, n_medium) - 0.08).abs() < 0.03,
            "medium miss rate {}",
            rate(medium_missed, n_medium)
        );
        assert!(
            (rate(small_missed, n_small) - 0.3).abs() < 0.05,
            "small miss rate {}",
            rate(small_missed, n_small)
        );
    }
}

//! What the network sees of one object: its points grouped for the PointNet++ stream in the working
//! frame, the semantic features (category trigrams and masked colour), the prior box; and batching
//! into tensors.

use super::config::{FlowConfig, Frame, Prior, SEMANTIC_DIM, TEXT_BUCKETS};
use super::net;
use crate::PredictError;
use candle_core::{Device, Tensor};
use nalgebra::{Matrix3, Rotation3, Vector3};
use posebench_core::{ObjectQuery, Observation, Pose};

/// The box a model refines: the `geometric` estimate, or the points' centroid and radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PriorBox {
    /// Centre in the working frame, m.
    pub centre_f_m: Vector3<f64>,
    /// Size, m.
    pub size_m: Vector3<f64>,
    /// Rotation `working_from_object`, when the prior has one.
    pub rotation_f: Option<Rotation3<f64>>,
}

/// Zeros the text part of semantic features (the first [`TEXT_BUCKETS`]), leaving the colour and
/// prior features.
pub fn drop_text(semantic: &mut [f32]) {
    let n = TEXT_BUCKETS.min(semantic.len());
    semantic[..n].fill(0.0);
}

/// One object as the network sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectInput {
    /// Grouped neighbour offsets `[M, K, 3]` (divided by the ball radius).
    pub grouped: Vec<f32>,
    /// Group centres `[M, 3]`.
    pub centres: Vec<f32>,
    /// The second local level ([`FlowConfig::sa2`]; empty without it).
    pub level2: Level2,
    /// The sampled points in farthest point order, centred and divided by the radius, `[points, 3]`
    /// (what the grouping is computed from: a cached sample is regrouped from these).
    pub points: Vec<f32>,
    /// The masked RGB crop, `[image_px, image_px, 3]` ([`FlowConfig::image_px`]; empty without it).
    pub crop: Vec<u8>,
    /// Semantic features `[SEMANTIC_DIM]`.
    pub semantic: Vec<f32>,
    /// Centroid of the points in the working frame, m.
    pub centroid_f_m: Vector3<f64>,
    /// Radius of the points, m.
    pub radius_m: f64,
    /// Rotation from the camera frame to the working frame: F, or with `frame = "geometric"` the
    /// fitted box's frame (every `_f` quantity of the input, its prior and its estimate is in it).
    pub f_from_camera: Rotation3<f64>,
    /// The box the heads refine.
    pub prior: PriorBox,
    /// Whether the working frame is the fitted box's (`frame = "geometric"` and the fit succeeded):
    /// `prior` is then that box, axes the identity.
    pub in_fitted_frame: bool,
}

impl ObjectInput {
    /// The same observation in another working frame W, given `w_from_f` (a rotation about the
    /// camera's origin): every point, offset and centre turned, the grouping unchanged (farthest point
    /// order and ball membership depend on distances only), the crop and semantics as they are.
    /// What a [`Stage::Refine`](super::config::Stage::Refine) network sees: W is the frame of the
    /// estimate it refines.
    pub fn in_frame(&self, w_from_f: &Rotation3<f64>) -> ObjectInput {
        let m = w_from_f.matrix().cast::<f32>();
        let turn = |v: &[f32]| -> Vec<f32> {
            v.chunks_exact(3)
                .flat_map(|p| {
                    let q = m * nalgebra::Vector3::new(p[0], p[1], p[2]);
                    [q.x, q.y, q.z]
                })
                .collect()
        };
        ObjectInput {
            grouped: turn(&self.grouped),
            centres: turn(&self.centres),
            level2: Level2 {
                index: self.level2.index.clone(),
                offsets: turn(&self.level2.offsets),
                centres: turn(&self.level2.centres),
            },
            points: turn(&self.points),
            crop: self.crop.clone(),
            semantic: self.semantic.clone(),
            centroid_f_m: w_from_f * self.centroid_f_m,
            radius_m: self.radius_m,
            f_from_camera: w_from_f * self.f_from_camera,
            prior: PriorBox {
                centre_f_m: w_from_f * self.prior.centre_f_m,
                size_m: self.prior.size_m,
                rotation_f: self.prior.rotation_f.map(|r| w_from_f * r),
            },
            in_fitted_frame: false,
        }
    }
}

/// The second set-abstraction level's grouping of one object ([`FlowConfig::sa2`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Level2 {
    /// For each of its `M2` centres, `K2` indices of first-level centres, `[M2, K2]`.
    pub index: Vec<u32>,
    /// Their offsets from the centre, divided by its ball radius, `[M2, K2, 3]`.
    pub offsets: Vec<f32>,
    /// Its centres, `[M2, 3]`.
    pub centres: Vec<f32>,
}

/// The gravity-aligned frame F of a camera: z = world up, x = the camera's horizontal view direction.
pub fn f_from_camera(world_from_camera: &Pose) -> Rotation3<f64> {
    let r = world_from_camera.rotation;
    let fwd = r * Vector3::z();
    let h = Vector3::new(fwd.x, fwd.y, 0.0);
    let x = if h.norm() > 1e-6 { h.normalize() } else { Vector3::x() };
    let z = Vector3::z();
    let y = z.cross(&x);
    let f_from_world =
        Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]));
    f_from_world * r
}

/// The semantic stream's input: a fixed-width feature vector per queried object. The default,
/// [`TrigramColour`], is computed here; an encoder with pretrained image features (DINO) plugs in
/// behind this interface (the network's first semantic layer takes `dim()` inputs).
pub trait SemanticEncoder: Send + Sync {
    /// Width of the features.
    fn dim(&self) -> usize;
    /// The features of one queried object.
    fn encode(&self, obs: &Observation, q: &ObjectQuery) -> Vec<f32>;
}

/// The default semantic encoder: hashed category trigrams and masked-RGB mean and spread
/// ([`semantic_features`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TrigramColour;

impl SemanticEncoder for TrigramColour {
    fn dim(&self) -> usize {
        SEMANTIC_DIM
    }

    fn encode(&self, obs: &Observation, q: &ObjectQuery) -> Vec<f32> {
        let (mut sum, mut sq, mut n) = ([0f64; 3], [0f64; 3], 0usize);
        for (i, _) in q.mask_hxw.iter().enumerate().filter(|(_, m)| **m) {
            for c in 0..3 {
                let x = f64::from(obs.rgb_hxwx3[3 * i + c]) / 255.0;
                sum[c] += x;
                sq[c] += x * x;
            }
            n += 1;
        }
        let n = n.max(1) as f64;
        let mean = sum.map(|s| s / n);
        let std: Vec<f64> = (0..3).map(|c| (sq[c] / n - mean[c] * mean[c]).max(0.0).sqrt()).collect();
        let stats =
            [mean[0] as f32, mean[1] as f32, mean[2] as f32, std[0] as f32, std[1] as f32, std[2] as f32];
        semantic_features(&q.category, stats)
    }
}

fn fnv(s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The semantic features: L2-normalised counts of hashed character trigrams of the category text, then
/// the mean and standard deviation of the masked RGB (0–1).
pub fn semantic_features(category: &str, rgb_mean_std: [f32; 6]) -> Vec<f32> {
    let text = format!("  {}  ", category.to_lowercase().replace(['_', '-'], " "));
    let chars: Vec<char> = text.chars().collect();
    let mut v = vec![0f32; SEMANTIC_DIM];
    for w in chars.windows(3) {
        let tri: String = w.iter().collect();
        v[(fnv(&tri) % TEXT_BUCKETS as u64) as usize] += 1.0;
    }
    let norm = v[..TEXT_BUCKETS].iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-6);
    for x in &mut v[..TEXT_BUCKETS] {
        *x /= norm;
    }
    v[TEXT_BUCKETS..].copy_from_slice(&rgb_mean_std);
    v
}

/// Farthest point sampling: `n` indices, starting from the point nearest the centroid.
pub fn farthest_points(points: &[Vector3<f64>], n: usize) -> Vec<usize> {
    if points.is_empty() {
        return Vec::new();
    }
    let c = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let first = (0..points.len())
        .min_by(|&a, &b| (points[a] - c).norm().total_cmp(&(points[b] - c).norm()))
        .unwrap_or(0);
    let mut chosen = vec![first];
    let mut d: Vec<f64> = points.iter().map(|p| (p - points[first]).norm_squared()).collect();
    while chosen.len() < n.min(points.len()) {
        let next = (0..points.len()).max_by(|&a, &b| d[a].total_cmp(&d[b])).unwrap_or(0);
        chosen.push(next);
        for (i, p) in points.iter().enumerate() {
            d[i] = d[i].min((p - points[next]).norm_squared());
        }
    }
    // Too few points: repeat them.
    let mut k = 0;
    while chosen.len() < n {
        chosen.push(chosen[k]);
        k += 1;
    }
    chosen
}

/// Builds the network input of one queried object (semantics from the default [`TrigramColour`]);
/// fails with too few depth points.
pub fn object_input(
    obs: &Observation,
    q: &ObjectQuery,
    cfg: &FlowConfig,
) -> Result<ObjectInput, PredictError> {
    let k = &obs.intrinsics;
    let w = k.width_px as usize;
    let pts: Vec<Vector3<f64>> = q
        .mask_hxw
        .iter()
        .enumerate()
        .filter(|(i, m)| **m && obs.depth_hxw_m[*i] > 0.0 && obs.depth_hxw_m[*i].is_finite())
        .map(|(i, _)| k.backproject((i % w) as f64, (i / w) as f64, f64::from(obs.depth_hxw_m[i])).coords)
        .collect();
    let semantic = TrigramColour.encode(obs, q);
    let fit = if cfg.prior == Prior::Geometric || cfg.frame == Frame::Geometric {
        cfg.fit.estimate(obs, q).ok()
    } else {
        None
    };
    let f_from_cam = match (&fit, cfg.frame) {
        (Some(e), Frame::Geometric) => e.camera_from_object.rotation.inverse(),
        _ => f_from_camera(&obs.world_from_camera),
    };
    let mut input = input_from_points(&pts, f_from_cam, semantic, cfg, q.instance_id)?;
    if let Some(px) = cfg.image_px {
        input.crop = masked_crop(obs, q, px);
    }
    // The fit in the working frame (in its own frame: centred at its centre, axes the identity).
    let fitted = fit.map(|e| PriorBox {
        centre_f_m: f_from_cam * e.camera_from_object.translation_m,
        size_m: e.size_m,
        rotation_f: Some(f_from_cam * e.camera_from_object.rotation),
    });
    if cfg.frame == Frame::Geometric
        && let Some(b) = fitted
    {
        input.prior = b;
        input.in_fitted_frame = true;
    }
    if cfg.prior == Prior::Geometric {
        // Without a geometric fit, the centroid prior stands (its features say so: zero offset and
        // rotation columns).
        set_prior(&mut input, fitted);
    }
    Ok(input)
}

/// Sets the coarse prior of an input and appends its features to the semantic vector.
pub fn set_prior(input: &mut ObjectInput, prior: Option<PriorBox>) {
    if let Some(p) = prior {
        input.prior = p;
    }
    let r = input.radius_m;
    let d = (input.prior.centre_f_m - input.centroid_f_m) / r;
    let ls = input.prior.size_m.map(|x| (x / r).max(1e-3).ln());
    let cols = input.prior.rotation_f.map_or([0.0; 6], |rot| {
        let m = rot.matrix();
        [m[(0, 0)], m[(1, 0)], m[(2, 0)], m[(0, 1)], m[(1, 1)], m[(2, 1)]]
    });
    input.semantic.extend([d.x, d.y, d.z, ls.x, ls.y, ls.z].iter().chain(cols.iter()).map(|x| *x as f32));
}

/// Builds the network input from an object's depth points in the camera frame (metres), the rotation
/// from the camera to F and its semantic features.
pub fn input_from_points(
    points_cam: &[Vector3<f64>],
    f_from_cam: Rotation3<f64>,
    semantic: Vec<f32>,
    cfg: &FlowConfig,
    instance_id: u32,
) -> Result<ObjectInput, PredictError> {
    let mut pts: Vec<Vector3<f64>> = points_cam.iter().map(|p| f_from_cam * p).collect();
    const MIN_POINTS: usize = 20;
    if pts.len() < MIN_POINTS {
        return Err(PredictError::TooFewPoints { instance_id, points: pts.len(), needed: MIN_POINTS });
    }
    if pts.len() > 4000 {
        let step = pts.len().div_ceil(4000);
        pts = pts.into_iter().step_by(step).collect();
    }
    // Trim outliers: farther than 3× the median distance from the coordinate-wise median (+1 cm).
    // (A simpler rule than `fit::trim_outliers`' MAD bound; the committed weights were trained with it.)
    let med = crate::fit::median_point(&pts);
    let md = crate::fit::median(pts.iter().map(|p| (p - med).norm()).collect());
    let kept: Vec<Vector3<f64>> =
        pts.iter().filter(|p| (*p - med).norm() <= 3.0 * md + 0.01).copied().collect();
    let pts = if kept.len() >= MIN_POINTS { kept } else { pts };
    let centroid = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    let mut dist: Vec<f64> = pts.iter().map(|p| (p - centroid).norm()).collect();
    dist.sort_by(f64::total_cmp);
    let radius = dist[(dist.len() * 95 / 100).min(dist.len() - 1)].max(0.01);
    let normed: Vec<Vector3<f64>> = pts.iter().map(|p| (p - centroid) / radius).collect();
    let order = farthest_points(&normed, cfg.points);
    let points: Vec<f32> =
        order.iter().flat_map(|&i| [normed[i].x as f32, normed[i].y as f32, normed[i].z as f32]).collect();
    // A two-level model groups the f32 points (as a cached sample is regrouped); the one-level
    // flow-v4 form the f64 ones it was trained with.
    let sampled: Vec<Vector3<f64>> =
        if cfg.sa2.is_some() { points_of(&points) } else { order.iter().map(|&i| normed[i]).collect() };
    let (grouped, centres, level2) = group(&sampled, cfg);
    Ok(ObjectInput {
        grouped,
        centres,
        level2,
        points,
        crop: Vec::new(),
        semantic,
        centroid_f_m: centroid,
        radius_m: radius,
        f_from_camera: f_from_cam,
        prior: PriorBox { centre_f_m: centroid, size_m: Vector3::repeat(radius), rotation_f: None },
        in_fitted_frame: false,
    })
}

/// Points stored as `[n, 3]` f32, as vectors.
pub fn points_of(flat: &[f32]) -> Vec<Vector3<f64>> {
    flat.chunks_exact(3).map(|p| Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))).collect()
}

/// The set-abstraction grouping of points in farthest point order: the first `groups` are the first
/// level's centres, each with the first `group_size` points within `ball_radius` (repeated when
/// fewer), offsets divided by the radius; with [`FlowConfig::sa2`], the first of those centres group
/// the first level's centres the same way.
pub fn group(sampled: &[Vector3<f64>], cfg: &FlowConfig) -> (Vec<f32>, Vec<f32>, Level2) {
    let (m, kk) = (cfg.groups, cfg.group_size);
    let mut grouped = Vec::with_capacity(m * kk * 3);
    let mut centres = Vec::with_capacity(m * 3);
    let mut nb: Vec<&Vector3<f64>> = Vec::with_capacity(kk);
    for c in sampled.iter().take(m) {
        nb.clear();
        nb.extend(sampled.iter().filter(|p| (*p - c).norm() <= cfg.ball_radius).take(kk));
        if nb.is_empty() {
            nb.push(c);
        }
        for j in 0..kk {
            let p = nb[j % nb.len()];
            let o = (p - c) / cfg.ball_radius;
            grouped.extend([o.x as f32, o.y as f32, o.z as f32]);
        }
        centres.extend([c.x as f32, c.y as f32, c.z as f32]);
    }
    let mut level2 = Level2::default();
    if let Some(l) = cfg.sa2 {
        let first = &sampled[..m.min(sampled.len())];
        let mut nb: Vec<usize> = Vec::with_capacity(l.group_size);
        for (ci, c) in first.iter().enumerate().take(l.groups) {
            nb.clear();
            nb.extend(
                (0..first.len()).filter(|&j| (first[j] - c).norm() <= l.ball_radius).take(l.group_size),
            );
            if nb.is_empty() {
                nb.push(ci);
            }
            for j in 0..l.group_size {
                let p = nb[j % nb.len()];
                let o = (first[p] - c) / l.ball_radius;
                level2.index.push(p as u32);
                level2.offsets.extend([o.x as f32, o.y as f32, o.z as f32]);
            }
            level2.centres.extend([c.x as f32, c.y as f32, c.z as f32]);
        }
    }
    (grouped, centres, level2)
}

/// The object's RGB inside its mask (zero outside), in the square around its mask's bounding box,
/// resampled (nearest pixel) to `px` × `px`, `[px, px, 3]`.
pub fn masked_crop(obs: &Observation, q: &ObjectQuery, px: usize) -> Vec<u8> {
    let w = obs.intrinsics.width_px as usize;
    let h = obs.intrinsics.height_px as usize;
    let [bx, by, bw, bh] = q.bbox_xywh.map(|v| v as f64);
    let side = bw.max(bh).max(1.0);
    let (x0, y0) = (bx + bw / 2.0 - side / 2.0, by + bh / 2.0 - side / 2.0);
    let mut crop = vec![0u8; px * px * 3];
    for r in 0..px {
        let y = (y0 + (r as f64 + 0.5) * side / px as f64).floor();
        for c in 0..px {
            let x = (x0 + (c as f64 + 0.5) * side / px as f64).floor();
            if x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64 {
                continue;
            }
            let i = y as usize * w + x as usize;
            if q.mask_hxw.get(i).copied().unwrap_or(false) {
                crop[3 * (r * px + c)..3 * (r * px + c) + 3]
                    .copy_from_slice(&obs.rgb_hxwx3[3 * i..3 * i + 3]);
            }
        }
    }
    crop
}

/// Inputs of several objects as one encoder batch.
pub fn batch(inputs: &[&ObjectInput]) -> net::EncoderBatch {
    let m1 = inputs.first().map_or(0, |i| i.centres.len() / 3) as u32;
    net::EncoderBatch {
        n: inputs.len(),
        grouped: inputs.iter().flat_map(|i| i.grouped.iter().copied()).collect(),
        centres: inputs.iter().flat_map(|i| i.centres.iter().copied()).collect(),
        // Level-2 indices into the batch's flattened first-level centres.
        index2: inputs
            .iter()
            .enumerate()
            .flat_map(|(b, i)| i.level2.index.iter().map(move |j| b as u32 * m1 + j))
            .collect(),
        offsets2: inputs.iter().flat_map(|i| i.level2.offsets.iter().copied()).collect(),
        centres2: inputs.iter().flat_map(|i| i.level2.centres.iter().copied()).collect(),
        crops: inputs.iter().flat_map(|i| i.crop.iter().map(|v| f32::from(*v) / 255.0)).collect(),
        semantic: inputs.iter().flat_map(|i| i.semantic.iter().copied()).collect(),
    }
}

/// Row-major flattening of rotations, `[n, 9]`.
pub fn flatten(rs: &[Rotation3<f64>], dev: &Device) -> candle_core::Result<Tensor> {
    let v: Vec<f32> = rs
        .iter()
        .flat_map(|r| {
            let m = r.matrix();
            (0..3).flat_map(move |i| (0..3).map(move |j| m[(i, j)] as f32))
        })
        .collect();
    Tensor::from_vec(v, (rs.len(), 9), dev)
}

/// Gram–Schmidt of a 6-D rotation (two columns).
pub fn rotation_from_6d(v: &[f32]) -> Rotation3<f64> {
    let a = Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]));
    let b = Vector3::new(f64::from(v[3]), f64::from(v[4]), f64::from(v[5]));
    let x = if a.norm() > 1e-9 { a.normalize() } else { Vector3::x() };
    let y0 = b - x * x.dot(&b);
    let y = if y0.norm() > 1e-9 {
        y0.normalize()
    } else {
        x.cross(&Vector3::z()).try_normalize(1e-9).unwrap_or(Vector3::y())
    };
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, x.cross(&y)]))
}

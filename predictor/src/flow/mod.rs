//! `flow`: an OMNI-PoseX-style predictor (`shared/notes/so3-flow.md`): a PointNet++ geometry stream
//! and a semantic stream fused by FiLM, box-centre and size regression, and rotation by flow matching
//! on SO(3) integrated with Heun's method from uniformly drawn starts, several hypotheses merged into
//! one rotation with a confidence.
//!
//! Frames ([`Frame`]): the network works either in a gravity-aligned frame F known from the camera
//! calibration (`world_from_camera`, as a robot has: z up, x the horizontal direction the camera looks
//! along), or — the committed model — in the frame of the training-free `geometric` box, where it
//! learns the box's labelling and residuals and [`refine`] snaps its rotation to the box's axis
//! permutations ([`Relabel`]: all of them, or — the committed setting — only those that decide whether
//! the object stands or lies, with the hypotheses' agreement on that as the confidence). Points are
//! centred on their centroid and scaled by their radius; translation is predicted as an offset from
//! the prior box's centre in radii, size as ln(size / [`size_reference`]).
//!
//! The semantic stream ([`semantic_features`]): the category text as hashed character trigrams (so
//! that an unseen `ketchup_bottle` shares features with a seen `bottle`), plus mean and spread of the
//! masked RGB — the mask-pooled stand-in for DINO features, which no model hub provides here.

pub mod net;
pub mod so3;
pub mod train;

use crate::{PosePredictor, PredictError, Prediction};
use candle_core::{DType, Device, Tensor};
use nalgebra::{Matrix3, Rotation3, Vector3};
use posebench_core::rng::Rng;
use posebench_core::{ObjectQuery, Observation, Pose, PoseEstimate};
use serde::{Deserialize, Serialize};
pub use so3::PathKind;

/// Trigram buckets of the category text.
pub const TEXT_BUCKETS: usize = 128;
/// Width of the semantic input: text buckets + RGB mean and standard deviation.
pub const SEMANTIC_DIM: usize = TEXT_BUCKETS + 6;
/// Width of the coarse-prior features (centre offset, log size ratio, two rotation columns).
pub const PRIOR_DIM: usize = 12;

/// A coarse prior the model refines.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Prior {
    /// None: the box is regressed from the points' centroid and radius, the rotation flows from
    /// uniform starts only.
    #[default]
    None,
    /// The training-free `geometric` estimate: its box conditions the network (as features), the
    /// centre and size are regressed as its residuals, and one hypothesis starts from its rotation.
    Geometric,
}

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

/// The frame the network works in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Frame {
    /// The gravity-aligned frame F of the camera ([`f_from_camera`]).
    #[default]
    Gravity,
    /// The frame of the training-free `geometric` box G (y along the support normal, x along the
    /// long side of its footprint), F when that fit fails. The network then learns what the fit
    /// cannot know — which box axis is the category's up, long and front axis — and its residuals.
    Geometric,
}

/// What follows the network at inference.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Refine {
    /// The network's output as it is.
    #[default]
    None,
    /// With `frame = "geometric"`: a rotation within `snap_deg` of an axis permutation of the
    /// fitted box (one of the 24 rotations mapping the object's axes onto the box's) becomes that
    /// permutation, so the depth fit's precision (support normal, footprint rectangle) is kept and the
    /// network decides the discrete labelling.
    Snap,
}

/// Where the box centre and size come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoxSource {
    /// The network's heads.
    #[default]
    Learned,
    /// With `frame = "geometric"` and a snapped rotation: the fitted box, its extents relabelled by the
    /// permutation; otherwise the heads.
    Fitted,
    /// The fitted box's extents (relabelled as in `fitted`) around the translation head's centre.
    Centre,
    /// As `fitted`, and an extent the heads predict larger (an occluded back) grows the box away from
    /// the camera; never smaller than what was observed, never along the support normal.
    Completed,
}

/// Which of the network's relabellings of the fitted box `refine = "snap"` accepts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Relabel {
    /// Any of the 24 axis permutations.
    #[default]
    Any,
    /// Only those that move the object's up axis (y) off the fitted box's (the support normal's):
    /// the network decides whether the object stands or lies on its side, and where it stands the
    /// fit's own labelling (footprint long side = x, front towards the camera) is kept. A lying
    /// labelling is also checked against the fitted box: the extent that becomes the object's y must
    /// be at least `tip_ratio` × each of the other two (what lies on its side is an object elongated
    /// along its up axis; a squat one rests on its base).
    UpAxis,
}

/// Rotation head (the paper's "continuous representation vs SO(3) flow" ablation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RotationHead {
    /// Flow matching on SO(3).
    Flow,
    /// Direct regression of a 6-D rotation (two columns, Gram–Schmidt).
    Regression6d,
}

/// Fusion of the two streams.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fusion {
    /// z = φ(γ(s) ⊙ g + β(s)).
    Film,
    /// z = φ([g, s]).
    Concat,
    /// z = φ(g).
    GeometryOnly,
    /// z = φ(s).
    SemanticOnly,
}

/// The model's configuration (saved next to its weights).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlowConfig {
    /// Rotation head.
    pub rotation: RotationHead,
    /// Fusion.
    pub fusion: Fusion,
    /// Training path.
    pub path: PathKind,
    /// Heun steps at inference.
    pub steps: usize,
    /// Hypotheses per object.
    pub hypotheses: usize,
    /// Points after farthest point sampling.
    pub points: usize,
    /// Set-abstraction groups (the first `groups` farthest points).
    pub groups: usize,
    /// Neighbours per group.
    pub group_size: usize,
    /// Ball-query radius, in units of the points' radius.
    pub ball_radius: f64,
    /// Seed of the inference starts.
    pub seed: u64,
    /// The coarse prior (`none` when absent from a config).
    #[serde(default)]
    pub prior: Prior,
    /// The working frame (`gravity` when absent).
    #[serde(default)]
    pub frame: Frame,
    /// Inference refinement (`none` when absent).
    #[serde(default)]
    pub refine: Refine,
    /// Snap radius of `refine = "snap"`, degrees.
    #[serde(default = "default_snap_deg")]
    pub snap_deg: f64,
    /// Box source at inference (`learned` when absent).
    #[serde(default, rename = "box")]
    pub box_source: BoxSource,
    /// With `refine = "snap"`: a merged rotation whose hypotheses agree less than this (the share
    /// within 15° of it; with `relabel = "up_axis"`, the share that puts the object's y along the same
    /// box axis) keeps the fit's own labelling (the identity in the fitted frame).
    #[serde(default)]
    pub min_confidence: f64,
    /// With `refine = "snap"`: which relabellings are accepted (`any` when absent).
    #[serde(default)]
    pub relabel: Relabel,
    /// With `relabel = "up_axis"`: the least ratio of the new up extent to the fitted box's other two
    /// extents for a lying labelling to be accepted (0 when absent: no check).
    #[serde(default)]
    pub tip_ratio: f64,
    /// The training-free fit behind `prior = "geometric"` and `frame = "geometric"`: the `geometric`
    /// baseline's parameters, its defaults when absent from a config. A saved model (`flow.json`)
    /// without it was trained against `Geometric::legacy()`, and is run with that (see
    /// [`config_from_meta`]).
    #[serde(default)]
    pub fit: crate::geometric::Geometric,
    /// The text features of a category the model was not trained on (`keep` when absent): its hashed
    /// trigrams as for any name, or none (`drop`: zeros, what a model trained with
    /// `[train] text_dropout` has seen for every category — a name it never saw then tells it nothing).
    #[serde(default)]
    pub unseen_text: UnseenText,
}

/// What `flow` does with the text of a category name outside its training vocabulary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnseenText {
    /// Its hashed trigrams, as for a seen name.
    #[default]
    Keep,
    /// Zeros in place of the text features (the colour features stay).
    Drop,
}

/// Zeros the text part of semantic features (the first [`TEXT_BUCKETS`]), leaving the colour and
/// prior features.
pub fn drop_text(semantic: &mut [f32]) {
    let n = TEXT_BUCKETS.min(semantic.len());
    semantic[..n].fill(0.0);
}

/// The configuration in a saved model's metadata (`flow.json`'s `model`). Models saved before the
/// fit was part of the configuration name none; they were trained against `Geometric::legacy()`.
pub fn config_from_meta(meta: &serde_json::Value) -> Result<FlowConfig, String> {
    let mut model = meta["model"].clone();
    if let Some(m) = model.as_object_mut()
        && !m.contains_key("fit")
    {
        let legacy =
            serde_json::to_value(crate::geometric::Geometric::legacy()).map_err(|e| e.to_string())?;
        m.insert("fit".into(), legacy);
    }
    serde_json::from_value(model).map_err(|e| format!("field `model`: {e}"))
}

fn default_snap_deg() -> f64 {
    20.0
}

impl FlowConfig {
    /// Width of the semantic-stream input.
    pub fn semantic_dim(&self) -> usize {
        SEMANTIC_DIM + if self.prior == Prior::Geometric { PRIOR_DIM } else { 0 }
    }
}

impl Default for FlowConfig {
    fn default() -> Self {
        FlowConfig {
            rotation: RotationHead::Flow,
            fusion: Fusion::Film,
            path: PathKind::Geodesic,
            steps: 5,
            hypotheses: 8,
            points: 256,
            groups: 64,
            group_size: 16,
            ball_radius: 0.4,
            seed: 20240806,
            prior: Prior::None,
            frame: Frame::Gravity,
            refine: Refine::None,
            snap_deg: default_snap_deg(),
            box_source: BoxSource::Learned,
            min_confidence: 0.0,
            relabel: Relabel::Any,
            tip_ratio: 0.0,
            fit: Default::default(),
            unseen_text: UnseenText::Keep,
        }
    }
}

/// One object as the network sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectInput {
    /// Grouped neighbour offsets `[M, K, 3]` (divided by the ball radius).
    pub grouped: Vec<f32>,
    /// Group centres `[M, 3]`.
    pub centres: Vec<f32>,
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
    let sampled: Vec<Vector3<f64>> = order.iter().map(|&i| normed[i]).collect();
    let (m, kk) = (cfg.groups, cfg.group_size);
    let mut grouped = Vec::with_capacity(m * kk * 3);
    let mut centres = Vec::with_capacity(m * 3);
    for c in sampled.iter().take(m) {
        let mut nb: Vec<&Vector3<f64>> =
            sampled.iter().filter(|p| (*p - c).norm() <= cfg.ball_radius).take(kk).collect();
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
    Ok(ObjectInput {
        grouped,
        centres,
        semantic,
        centroid_f_m: centroid,
        radius_m: radius,
        f_from_camera: f_from_cam,
        prior: PriorBox { centre_f_m: centroid, size_m: Vector3::repeat(radius), rotation_f: None },
        in_fitted_frame: false,
    })
}

/// Inputs of several objects as one encoder batch.
pub fn batch(inputs: &[&ObjectInput]) -> net::EncoderBatch {
    net::EncoderBatch {
        n: inputs.len(),
        grouped: inputs.iter().flat_map(|i| i.grouped.iter().copied()).collect(),
        centres: inputs.iter().flat_map(|i| i.centres.iter().copied()).collect(),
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

/// The weights and configuration committed with the project (`posebench train configs/flow.toml`).
pub const COMMITTED_WEIGHTS: &[u8] = include_bytes!("../../weights/flow.safetensors");
/// Its configuration (JSON).
pub const COMMITTED_CONFIG: &str = include_str!("../../weights/flow.json");

/// One estimate in F: rotation `F_from_object`, confidence, box centre (m) and size (m).
pub type EstimateF = (Rotation3<f64>, f64, Vector3<f64>, Vector3<f64>);

/// The `flow` predictor.
pub struct FlowPredictor {
    net: net::FlowNet,
    cfg: FlowConfig,
    dev: Device,
    /// The categories the model was trained on (`flow.json`'s `categories`; empty: not known, every
    /// name counts as unseen for `unseen_text`).
    vocabulary: Vec<String>,
}

impl FlowPredictor {
    /// The committed model.
    pub fn committed() -> Result<Self, String> {
        let meta: serde_json::Value =
            serde_json::from_str(COMMITTED_CONFIG).map_err(|e| format!("weights/flow.json: {e}"))?;
        let cfg = config_from_meta(&meta).map_err(|e| format!("weights/flow.json: {e}"))?;
        Ok(Self::from_bytes(COMMITTED_WEIGHTS.to_vec(), cfg)?.with_vocabulary(vocabulary(&meta)))
    }

    /// The same model knowing the categories it was trained on (for `unseen_text`).
    pub fn with_vocabulary(mut self, categories: Vec<String>) -> Self {
        self.vocabulary = categories;
        self
    }

    /// Whether `category` is outside the training vocabulary.
    pub fn is_unseen(&self, category: &str) -> bool {
        !self.vocabulary.iter().any(|c| c == category)
    }

    /// A model from safetensors bytes and its configuration.
    pub fn from_bytes(weights: Vec<u8>, cfg: FlowConfig) -> Result<Self, String> {
        let dev = Device::Cpu;
        let vb = candle_nn::VarBuilder::from_buffered_safetensors(weights, DType::F32, &dev)
            .map_err(|e| e.to_string())?;
        let net =
            net::FlowNet::new(&cfg, vb).map_err(|e| format!("weights do not fit the configuration: {e}"))?;
        Ok(FlowPredictor { net, cfg, dev, vocabulary: Vec::new() })
    }

    /// A model around an already built network (training evaluates through this).
    pub fn from_net(net: net::FlowNet, cfg: FlowConfig) -> Self {
        FlowPredictor { net, cfg, dev: Device::Cpu, vocabulary: Vec::new() }
    }

    /// The configuration (inference settings such as `steps` may be changed).
    pub fn config_mut(&mut self) -> &mut FlowConfig {
        &mut self.cfg
    }

    /// Rotation in F, box centre in F (m) and size (m) of each input.
    pub fn estimate_f(
        &self,
        inputs: &[&ObjectInput],
        rngs: &mut [Rng],
    ) -> candle_core::Result<Vec<EstimateF>> {
        let n = inputs.len();
        let z = self.net.encode(&batch(inputs), &self.dev)?;
        let (dt, ls) = self.net.box_heads(&z)?;
        let (dt, ls) = (net::rows(&dt)?, net::rows(&ls)?);
        let rotations: Vec<(Rotation3<f64>, f64)> = match self.cfg.rotation {
            RotationHead::Regression6d => {
                net::rows(&self.net.rotation_6d(&z)?)?.iter().map(|v| (rotation_from_6d(v), 1.0)).collect()
            }
            RotationHead::Flow => {
                let k = self.cfg.hypotheses.max(1);
                let idx: Vec<u32> = (0..n as u32).flat_map(|i| std::iter::repeat_n(i, k)).collect();
                let zr = z.index_select(&Tensor::from_vec(idx, n * k, &self.dev)?, 0)?;
                let mut rs: Vec<Rotation3<f64>> = rngs
                    .iter_mut()
                    .flat_map(|rng| (0..k).map(|_| so3::uniform(rng)).collect::<Vec<_>>())
                    .collect();
                let steps = self.cfg.steps.max(1);
                let h = 1.0 / steps as f64;
                let mut err = None;
                let mut field = |batch: &[Rotation3<f64>], t: f64| -> Vec<Vector3<f64>> {
                    let out = flatten(batch, &self.dev)
                        .and_then(|r| {
                            self.net.velocity(&zr, &r, &Tensor::full(t as f32, batch.len(), &self.dev)?)
                        })
                        .and_then(|v| net::rows(&v));
                    match out {
                        Ok(rows) => rows
                            .iter()
                            .map(|v| Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])))
                            .collect(),
                        Err(e) => {
                            err = Some(e);
                            vec![Vector3::zeros(); batch.len()]
                        }
                    }
                };
                for s in 0..steps {
                    rs = so3::heun_steps(&rs, s as f64 * h, h, &mut field);
                }
                if let Some(e) = err {
                    return Err(e);
                }
                let up_axis = self.cfg.relabel == Relabel::UpAxis;
                rs.chunks(k)
                    .map(|c| {
                        let (r, conf) = so3::merge(c, 15f64.to_radians());
                        (r, if up_axis { up_axis_agreement(c, &r) } else { conf })
                    })
                    .collect()
            }
        };
        Ok((0..n)
            .map(|i| {
                let inp = inputs[i];
                // The heads regress residuals of the prior box's centre (what training targets).
                let t = inp.prior.centre_f_m
                    + Vector3::new(f64::from(dt[i][0]), f64::from(dt[i][1]), f64::from(dt[i][2]))
                        * inp.radius_m;
                let s = Vector3::new(f64::from(ls[i][0]), f64::from(ls[i][1]), f64::from(ls[i][2]))
                    .map(|x| x.clamp(-5.0, 5.0).exp())
                    .component_mul(&size_reference(inp));
                refine(&self.cfg, inp, (rotations[i].0, rotations[i].1, t, s))
            })
            .collect())
    }
}

/// The 24 rotations that map the coordinate axes onto signed coordinate axes (the cube's group).
pub fn axis_permutations() -> Vec<Rotation3<f64>> {
    let mut out = Vec::with_capacity(24);
    for perm in [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]] {
        for signs in 0..8u8 {
            let mut m = Matrix3::zeros();
            for (col, &row) in perm.iter().enumerate() {
                m[(row, col)] = if signs >> col & 1 == 1 { -1.0 } else { 1.0 };
            }
            if m.determinant() > 0.0 {
                out.push(Rotation3::from_matrix_unchecked(m));
            }
        }
    }
    out
}

/// The size target of a sample: the box's extents along the object's own axes, or — in the fitted
/// frame — along the fitted box's axes (`Σ_j |R_ij| size_j`), so that the size head completes the
/// fitted box whatever labelling the rotation head chooses.
pub fn size_target(inp: &ObjectInput, rotation: &Rotation3<f64>, size_m: &Vector3<f64>) -> Vector3<f64> {
    if inp.in_fitted_frame { rotation.matrix().abs() * size_m } else { *size_m }
}

/// What the size head's output scales: it regresses `ln(size / reference)` per axis, the reference
/// being the fitted box's extents in its frame (so zero means "the fit is right" and the head learns
/// only what the depth could not see) and the points' radius otherwise.
pub fn size_reference(inp: &ObjectInput) -> Vector3<f64> {
    if inp.in_fitted_frame { inp.prior.size_m.map(|x| x.max(1e-3)) } else { Vector3::repeat(inp.radius_m) }
}

/// The inference refinement ([`Refine`], [`BoxSource`]) of one estimate in the working frame (`s`:
/// the size head's output, along the fitted box's axes when the input is in its frame).
pub fn refine(cfg: &FlowConfig, inp: &ObjectInput, est: EstimateF) -> EstimateF {
    let (r, conf, t, s) = est;
    if !inp.in_fitted_frame {
        return (r, conf, t, s);
    }
    let (nearest, d) = axis_permutations()
        .into_iter()
        .map(|p| (p, so3::angle(&r, &p)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((Rotation3::identity(), 0.0));
    let relabel = |g: &Vector3<f64>, p: &Rotation3<f64>| {
        let row = box_axes(p);
        Vector3::new(g[row[0]], g[row[1]], g[row[2]])
    };
    let snapped = match cfg.refine {
        Refine::Snap if conf < cfg.min_confidence => Rotation3::identity(),
        // The object's y stays on the box's y: it stands as the fit found it.
        Refine::Snap
            if cfg.relabel == Relabel::UpAxis && !tips(cfg, &inp.prior.size_m, box_axes(&nearest)[1]) =>
        {
            Rotation3::identity()
        }
        Refine::Snap if d <= cfg.snap_deg.to_radians() => nearest,
        _ => return (r, conf, t, relabel(&s, &nearest)),
    };
    match cfg.box_source {
        BoxSource::Learned => (snapped, conf, t, relabel(&s, &snapped)),
        BoxSource::Fitted => (snapped, conf, inp.prior.centre_f_m, relabel(&inp.prior.size_m, &snapped)),
        BoxSource::Centre => (snapped, conf, t, relabel(&inp.prior.size_m, &snapped)),
        BoxSource::Completed => {
            let mut size = inp.prior.size_m;
            let mut centre = inp.prior.centre_f_m;
            // Never along the support normal (the fitted box's y): its height is measured from the plane.
            for i in [0, 2] {
                if s[i] <= size[i] {
                    continue;
                }
                let axis = Vector3::from_fn(|k, _| if k == i { 1.0 } else { 0.0 });
                // The camera is the origin of the working frame: grow away from it.
                let away = if centre.dot(&axis) >= 0.0 { 1.0 } else { -1.0 };
                centre += axis * (away * (s[i] - size[i]) / 2.0);
                size[i] = s[i];
            }
            (snapped, conf, centre, relabel(&size, &snapped))
        }
    }
}

/// For each object axis j, the working-frame axis it lies nearest (sign ignored).
fn box_axes(r: &Rotation3<f64>) -> [usize; 3] {
    let m = r.matrix();
    [0, 1, 2].map(|j| (0..3).max_by(|&a, &b| m[(a, j)].abs().total_cmp(&m[(b, j)].abs())).unwrap_or(j))
}

/// The confidence of `relabel = "up_axis"`, which decides only which box axis the object's y lies
/// along: the share of hypotheses that put it along the same axis as the merged rotation.
pub fn up_axis_agreement(hypotheses: &[Rotation3<f64>], merged: &Rotation3<f64>) -> f64 {
    let up = box_axes(merged)[1];
    hypotheses.iter().filter(|h| box_axes(h)[1] == up).count() as f64 / hypotheses.len().max(1) as f64
}

/// Whether `relabel = "up_axis"` accepts making the fitted box's axis `up` the object's y: another
/// axis than the support normal (1), at least `tip_ratio` × as long as each of the other two.
fn tips(cfg: &FlowConfig, fitted_m: &Vector3<f64>, up: usize) -> bool {
    up != 1 && (0..3).filter(|&i| i != up).all(|i| fitted_m[up] >= cfg.tip_ratio * fitted_m[i])
}

/// Stands in for `flow` when its weights cannot be loaded: every object fails with the reason.
pub struct Unavailable(pub String);

impl PosePredictor for Unavailable {
    fn id(&self) -> &str {
        "flow"
    }

    fn predict(&mut self, obs: &Observation) -> Vec<Prediction> {
        obs.objects
            .iter()
            .map(|q| {
                Err(PredictError::Failed {
                    instance_id: q.instance_id,
                    message: format!("flow model unavailable: {}", self.0),
                })
            })
            .collect()
    }
}

/// The registry's `flow`: the committed model, or [`Unavailable`] with the reason.
pub fn build_committed() -> Box<dyn PosePredictor> {
    match FlowPredictor::committed() {
        Ok(p) => Box::new(p),
        Err(e) => Box::new(Unavailable(e)),
    }
}

/// A model trained by `posebench train` (`DIR/flow.safetensors` and `DIR/flow.json`).
pub fn load_dir(dir: &std::path::Path) -> Result<FlowPredictor, String> {
    let w = dir.join("flow.safetensors");
    let j = dir.join("flow.json");
    let weights = std::fs::read(&w).map_err(|e| format!("{}: cannot read: {e}", w.display()))?;
    let meta: serde_json::Value = std::fs::read_to_string(&j)
        .map_err(|e| format!("{}: cannot read: {e}", j.display()))
        .and_then(|t| serde_json::from_str(&t).map_err(|e| format!("{}: {e}", j.display())))?;
    let cfg = config_from_meta(&meta).map_err(|e| format!("{}: {e}", j.display()))?;
    Ok(FlowPredictor::from_bytes(weights, cfg)
        .map_err(|e| format!("{}: {e}", w.display()))?
        .with_vocabulary(vocabulary(&meta)))
}

/// The training categories a saved model's metadata lists (`categories`; none when absent).
fn vocabulary(meta: &serde_json::Value) -> Vec<String> {
    meta["categories"]
        .as_array()
        .map(|a| a.iter().filter_map(|c| c.as_str().map(str::to_owned)).collect())
        .unwrap_or_default()
}

impl PosePredictor for FlowPredictor {
    fn id(&self) -> &str {
        "flow"
    }

    fn predict(&mut self, obs: &Observation) -> Vec<Prediction> {
        let inputs: Vec<Result<ObjectInput, PredictError>> = obs
            .objects
            .iter()
            .map(|q| {
                let mut input = object_input(obs, q, &self.cfg)?;
                if self.cfg.unseen_text == UnseenText::Drop && self.is_unseen(&q.category) {
                    drop_text(&mut input.semantic);
                }
                Ok(input)
            })
            .collect();
        let ok: Vec<&ObjectInput> = inputs.iter().filter_map(|r| r.as_ref().ok()).collect();
        let mut rngs: Vec<Rng> = obs
            .objects
            .iter()
            .zip(&inputs)
            .filter(|(_, r)| r.is_ok())
            .map(|(q, _)| {
                Rng::for_stage(
                    self.cfg.seed,
                    u64::from(q.instance_id),
                    &format!("flow/{}/{}", obs.scene_id, obs.view),
                )
            })
            .collect();
        let estimates = if ok.is_empty() { Ok(Vec::new()) } else { self.estimate_f(&ok, &mut rngs) };
        let mut it = match estimates {
            Ok(v) => v.into_iter(),
            Err(e) => {
                return obs
                    .objects
                    .iter()
                    .map(|q| {
                        Err(PredictError::Failed {
                            instance_id: q.instance_id,
                            message: format!("network: {e}"),
                        })
                    })
                    .collect();
            }
        };
        obs.objects
            .iter()
            .zip(inputs)
            .map(|(q, inp)| {
                let inp = inp?;
                let (r_f, conf, t_f, size) = it.next().ok_or_else(|| PredictError::Failed {
                    instance_id: q.instance_id,
                    message: "missing network output".into(),
                })?;
                let cam_from_f = inp.f_from_camera.inverse();
                Ok(PoseEstimate {
                    instance_id: q.instance_id,
                    camera_from_object: Pose::new(cam_from_f * r_f, cam_from_f * t_f),
                    size_m: size,
                    score: conf,
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    fn cube_points() -> Vec<Vector3<f64>> {
        let mut rng = Rng::new(4);
        (0..600)
            .map(|_| {
                Vector3::new(rng.range(-0.03, 0.03), rng.range(-0.03, 0.03), 0.8 + rng.range(-0.03, 0.03))
            })
            .collect()
    }

    #[test]
    fn inputs_are_centred_scaled_and_grouped() {
        let cfg = FlowConfig::default();
        let inp = input_from_points(&cube_points(), Rotation3::identity(), vec![0.0; SEMANTIC_DIM], &cfg, 1)
            .unwrap();
        assert_eq!(inp.grouped.len(), cfg.groups * cfg.group_size * 3);
        assert_eq!(inp.centres.len(), cfg.groups * 3);
        assert!((inp.centroid_f_m - Vector3::new(0.0, 0.0, 0.8)).norm() < 0.005);
        // Every grouped offset lies within the ball (divided by its radius).
        assert!(
            inp.grouped.chunks(3).all(|o| (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]).sqrt() <= 1.0 + 1e-5)
        );
        assert_eq!(inp.prior.centre_f_m, inp.centroid_f_m);
        let few =
            input_from_points(&cube_points()[..5], Rotation3::identity(), vec![0.0; SEMANTIC_DIM], &cfg, 9);
        assert!(matches!(few, Err(PredictError::TooFewPoints { instance_id: 9, .. })));
    }

    #[test]
    fn a_geometric_prior_becomes_features_the_heads_refine() {
        let cfg = FlowConfig { prior: Prior::Geometric, ..Default::default() };
        let mut inp =
            input_from_points(&cube_points(), Rotation3::identity(), vec![0.0; SEMANTIC_DIM], &cfg, 1)
                .unwrap();
        let prior = PriorBox {
            centre_f_m: inp.centroid_f_m + Vector3::new(0.0, 0.0, 0.01),
            size_m: Vector3::new(0.06, 0.06, 0.06),
            rotation_f: Some(Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3)),
        };
        set_prior(&mut inp, Some(prior));
        assert_eq!(inp.semantic.len(), cfg.semantic_dim());
        let f = &inp.semantic[SEMANTIC_DIM..];
        assert!((f64::from(f[2]) - 0.01 / inp.radius_m).abs() < 1e-5);
        assert!((f64::from(f[3]) - (0.06 / inp.radius_m).ln()).abs() < 1e-5);
        assert!((f64::from(f[6]) - 0.3f64.cos()).abs() < 1e-6);
        // A model with the prior takes the wider semantic input.
        let (_, net) = train::fresh(&cfg, 1).unwrap();
        let z = net.encode(&batch(&[&inp]), &Device::Cpu).unwrap();
        assert_eq!(z.dims(), &[1, net::Z_DIM]);
    }

    #[test]
    fn text_dropout_trains_a_textless_pathway_and_unseen_names_can_drop_their_text() {
        let cfg = FlowConfig { points: 64, groups: 16, group_size: 8, hypotheses: 2, ..Default::default() };
        let stats = [0.5, 0.4, 0.3, 0.1, 0.1, 0.1];
        let mut sem = semantic_features("tea box", stats);
        drop_text(&mut sem);
        assert!(sem[..TEXT_BUCKETS].iter().all(|x| *x == 0.0));
        assert_eq!(&sem[TEXT_BUCKETS..], &stats, "the colour features stay");
        let samples: Vec<train::TrainSample> = (0..4)
            .map(|i| train::TrainSample {
                input: input_from_points(
                    &cube_points(),
                    Rotation3::identity(),
                    semantic_features(["tea box", "book"][i % 2], stats),
                    &cfg,
                    i as u32,
                )
                .unwrap(),
                rotation_f: Rotation3::from_axis_angle(&Vector3::z_axis(), 0.2 * i as f64),
                centre_f_m: Vector3::new(0.0, 0.0, 0.8),
                size_m: Vector3::repeat(0.06),
                symmetry: posebench_core::SymLabel::NONE,
                category: "tea_box".into(),
            })
            .collect();
        let curve = |text_dropout: f64| {
            let tc = train::TrainConfig { steps: 25, batch: 4, draws: 2, lr: 1e-3, seed: 3, text_dropout };
            let (varmap, net) = train::fresh(&cfg, 5).unwrap();
            train::train(&varmap, &net, &cfg, &samples, &tc, &mut |_| {}).unwrap()
        };
        assert_eq!(curve(0.5), curve(0.5), "deterministic given the seed");
        assert_ne!(curve(0.0), curve(0.5), "dropped text must change what the network sees");
        let (_, net) = train::fresh(&cfg, 5).unwrap();
        let p = FlowPredictor::from_net(net, cfg).with_vocabulary(vec!["tea_box".into(), "book".into()]);
        assert!(!p.is_unseen("tea_box") && p.is_unseen("teapot"));
    }

    #[test]
    fn the_cube_group_has_24_proper_signed_permutations() {
        let ps = axis_permutations();
        assert_eq!(ps.len(), 24);
        for (i, a) in ps.iter().enumerate() {
            assert!((a.matrix().determinant() - 1.0).abs() < 1e-12);
            assert!(a.matrix().iter().all(|x| *x == 0.0 || x.abs() == 1.0));
            assert!(ps[i + 1..].iter().all(|b| so3::angle(a, b) > 1.0));
        }
    }

    /// An input in the frame of a fitted box with this centre and these extents.
    fn fitted_input(cfg: &FlowConfig, centre: Vector3<f64>, size: Vector3<f64>) -> ObjectInput {
        let mut inp =
            input_from_points(&cube_points(), Rotation3::identity(), vec![0.0; SEMANTIC_DIM], cfg, 1)
                .unwrap();
        inp.prior = PriorBox { centre_f_m: centre, size_m: size, rotation_f: Some(Rotation3::identity()) };
        inp.in_fitted_frame = true;
        inp
    }

    #[test]
    fn snapping_keeps_the_fit_and_relabels_its_extents() {
        let cfg = FlowConfig {
            frame: Frame::Geometric,
            refine: Refine::Snap,
            box_source: BoxSource::Fitted,
            ..Default::default()
        };
        let centre = Vector3::new(0.1, 0.0, 1.0);
        let mut inp = fitted_input(&cfg, centre, Vector3::new(0.2, 0.1, 0.05));
        let quarter = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        // The size target is along the box's axes: object x (0.1) lies along its y.
        let truth = Vector3::new(0.1, 0.2, 0.05);
        assert!((size_target(&inp, &quarter, &truth) - Vector3::new(0.2, 0.1, 0.05)).norm() < 1e-12);
        let near = quarter * so3::exp(&Vector3::new(0.05, -0.08, 0.06));
        // Learned extents along the box's axes x, y, z.
        let learned = (Vector3::new(0.11, 0.02, 0.98), Vector3::new(0.3, 0.5, 0.04));
        // Fitted: the rotation becomes the permutation, the extents follow it (object x lies along the
        // box's y, object y along its x), the centre is the fit's.
        let (r, _, t, s) = refine(&cfg, &inp, (near, 0.9, learned.0, learned.1));
        assert!(so3::angle(&r, &quarter) < 1e-12);
        assert_eq!(t, centre);
        assert_eq!(s, truth);
        // Completed: a larger learned extent grows the box away from the camera (+x here), except
        // along the support normal (the box's y: 0.5 is ignored).
        let cfg_c = FlowConfig { box_source: BoxSource::Completed, ..cfg.clone() };
        let (_, _, t, s) = refine(&cfg_c, &inp, (near, 0.9, learned.0, learned.1));
        assert!((s - Vector3::new(0.1, 0.3, 0.05)).norm() < 1e-12);
        assert!((t - (centre + Vector3::new(0.05, 0.0, 0.0))).norm() < 1e-12);
        // Hypotheses that disagree keep the fit's labelling.
        let cfg_g = FlowConfig { min_confidence: 0.95, ..cfg.clone() };
        let (r, _, _, s) = refine(&cfg_g, &inp, (near, 0.9, learned.0, learned.1));
        assert_eq!((r, s), (Rotation3::identity(), Vector3::new(0.2, 0.1, 0.05)));
        // Beyond the snap radius, or without the fitted frame, the network's rotation stands.
        let far = quarter * so3::exp(&Vector3::new(0.4, 0.0, 0.0));
        assert_eq!(refine(&cfg, &inp, (far, 0.9, learned.0, learned.1)).0, far);
        inp.in_fitted_frame = false;
        assert_eq!(refine(&cfg, &inp, (near, 0.9, learned.0, learned.1)).0, near);
    }

    #[test]
    fn up_axis_relabelling_tips_only_boxes_elongated_along_the_new_up() {
        let cfg = FlowConfig {
            frame: Frame::Geometric,
            refine: Refine::Snap,
            box_source: BoxSource::Fitted,
            relabel: Relabel::UpAxis,
            ..Default::default()
        };
        // The fit: 0.2 along x (its footprint's long side), 0.1 high (y), 0.05 deep.
        let fitted = Vector3::new(0.2, 0.1, 0.05);
        let inp = fitted_input(&cfg, Vector3::new(0.0, 0.0, 1.0), fitted);
        let wobble = so3::exp(&Vector3::new(0.03, -0.02, 0.04));
        let head = (Vector3::zeros(), Vector3::repeat(0.1));
        // Lying: the object's y along the box's x (0.2, the longest extent) — accepted.
        let lying = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let (r, _, _, s) = refine(&cfg, &inp, (lying * wobble, 0.9, head.0, head.1));
        assert!(so3::angle(&r, &lying) < 1e-12);
        assert_eq!(s, Vector3::new(0.1, 0.2, 0.05));
        // Standing, turned a quarter about its up axis: the fit's own labelling is kept.
        let turned = Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
        let (r, _, _, s) = refine(&cfg, &inp, (turned * wobble, 0.9, head.0, head.1));
        assert_eq!((r, s), (Rotation3::identity(), fitted));
        // Lying along the box's z (0.05, shorter than the height): no tip once tip_ratio asks for
        // an up extent at least as long as the others; the same for the x tip at tip_ratio 2.5.
        let onto_z = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        assert!(so3::angle(&refine(&cfg, &inp, (onto_z, 0.9, head.0, head.1)).0, &onto_z) < 1e-12);
        let strict = FlowConfig { tip_ratio: 1.0, ..cfg.clone() };
        assert_eq!(refine(&strict, &inp, (onto_z, 0.9, head.0, head.1)).0, Rotation3::identity());
        assert!(so3::angle(&refine(&strict, &inp, (lying, 0.9, head.0, head.1)).0, &lying) < 1e-12);
        let stricter = FlowConfig { tip_ratio: 2.5, ..cfg.clone() };
        assert_eq!(refine(&stricter, &inp, (lying, 0.9, head.0, head.1)).0, Rotation3::identity());
        // The confidence counts hypotheses by the axis the object's y lies along, whatever their
        // turn about it: three of four put y along the box's x here.
        let hs = [lying, lying * so3::exp(&Vector3::new(0.0, 2.0, 0.0)), lying * wobble, turned];
        assert!((up_axis_agreement(&hs, &lying) - 0.75).abs() < 1e-12);
        let gated = FlowConfig { min_confidence: 0.8, ..cfg.clone() };
        assert_eq!(refine(&gated, &inp, (lying, 0.75, head.0, head.1)).0, Rotation3::identity());
    }

    #[test]
    fn a_saved_model_carries_its_fit_and_an_old_one_gets_the_legacy_fit() {
        use crate::geometric::Geometric;
        let cfg = FlowConfig { frame: Frame::Geometric, ..Default::default() };
        assert_eq!(cfg.fit, Geometric::default());
        // Saved with its fit: read back as saved.
        let custom =
            FlowConfig { fit: Geometric { max_tilt_deg: 10.0, ..Geometric::default() }, ..cfg.clone() };
        let meta = serde_json::json!({ "model": custom });
        assert_eq!(config_from_meta(&meta).unwrap(), custom);
        // Saved before the fit was recorded: the fit it was trained against.
        let mut old = serde_json::to_value(&cfg).unwrap();
        old.as_object_mut().unwrap().remove("fit");
        let read = config_from_meta(&serde_json::json!({ "model": old })).unwrap();
        assert_eq!(read, FlowConfig { fit: Geometric::legacy(), ..cfg });
        assert_ne!(Geometric::legacy(), Geometric::default());
        // A bad fit field is named.
        let mut bad = serde_json::to_value(&custom).unwrap();
        bad["fit"]["support"] = "lowest".into();
        let e = config_from_meta(&serde_json::json!({ "model": bad })).unwrap_err();
        assert!(e.contains("model") && e.contains("lowest"), "{e}");
    }
}

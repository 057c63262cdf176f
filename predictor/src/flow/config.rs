//! The model's configuration (saved beside its weights in `flow.json`): heads, fusion, working
//! frame, prior, inference refinement and the training-free fit behind it.

use super::so3::PathKind;
use serde::{Deserialize, Serialize};

/// The weights of the committed `flow` model, the network alone (`posebench train configs/flow.toml`).
pub const COMMITTED_WEIGHTS: &[u8] = include_bytes!("../../weights/flow.safetensors");
/// Its configuration (JSON).
pub const COMMITTED_CONFIG: &str = include_str!("../../weights/flow.json");
/// The weights of the committed `flow` model's refiner ([`Stage::Refine`], `posebench train
/// configs/flow-refiner.toml`), run after it `refine_passes` times.
pub const COMMITTED_REFINER_WEIGHTS: &[u8] = include_bytes!("../../weights/flow-refiner.safetensors");
/// Its configuration (JSON).
pub const COMMITTED_REFINER_CONFIG: &str = include_str!("../../weights/flow-refiner.json");
/// The weights of the committed `geometric+flow` hybrid, flow-v4 (`posebench train
/// configs/geometric-flow.toml`): a network in the geometric fit's frame whose standing/lying
/// decision relabels the fitted box.
pub const HYBRID_WEIGHTS: &[u8] = include_bytes!("../../weights/geometric-flow.safetensors");
/// Its configuration (JSON).
pub const HYBRID_CONFIG: &str = include_str!("../../weights/geometric-flow.json");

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
    /// The heads' box, grown along the estimated rotation's axes until it covers the observed points
    /// (their 2nd to 98th percentile along each axis): no fit, only the network's rotation and the
    /// object's own depth points (the `flow` variant "extents refined against the points").
    Cover,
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

/// What a trained network estimates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// The object's pose from its observation (in the working frame).
    #[default]
    Estimate,
    /// The residual of another network's estimate: its input is the observation expressed in the
    /// frame of that estimate (the points turned by its inverse rotation), its rotation head gives
    /// `estimate_from_object`, its box heads the centre and size in that frame. Trained on the true
    /// poses turned by random rotations up to `[train] perturb_deg`; at inference it follows the
    /// model whose folder holds it (`refiner/`), `refine_passes` times.
    Refine,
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
    /// Tracking mode (a sequence's frames): start each object's rotation flow from its estimate of
    /// the previous frame (carried into this camera by the known camera motion) instead of from
    /// noise — every hypothesis enters the path at `warm_t` between a noise draw and that estimate
    /// and takes `warm_steps` Heun steps to t = 1. Off when absent (each frame alone).
    #[serde(default)]
    pub warm_start: Option<WarmStart>,
    /// A second local set-abstraction level between the first and the global one (PointNet++'s
    /// two-level form): its groups are the first `groups` of the first level's centres (farthest
    /// point order nests), each pooling the first level's features of up to `group_size` of them
    /// within `ball_radius`. Absent (the flow-v4 form): one local level, then the global one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sa2: Option<SaLevel>,
    /// The appearance stream: a small convolutional encoder of the object's masked RGB crop,
    /// resized to `image_px` × `image_px`, trained with the rest and fused with the text and colour
    /// features before FiLM. Absent: text and colour statistics only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_px: Option<usize>,
    /// What the network estimates: the pose (absent), or the residual of another model's ([`Stage`]).
    #[serde(default, skip_serializing_if = "is_estimate")]
    pub stage: Stage,
    /// Passes of the model's refiner (its folder's `refiner/`, the committed `flow-refiner.*`), each
    /// re-expressing the observation in the frame of the current estimate; 0 runs the estimating
    /// network alone. In a refiner's configuration: the passes of the refiner after it (its folder's
    /// `refiner/`). Without a refiner it has no effect (and `--flow-set` refuses it).
    #[serde(default = "one_pass")]
    pub refine_passes: usize,
    /// Whether a refiner's pass also moves the box centre to its translation head's (false when
    /// absent: the centre stays the estimating network's, which works in the gravity frame F, where
    /// the camera's direction — what an occluded back depends on — is known; the refiner gives the
    /// rotation and the size).
    #[serde(default)]
    pub refiner_centre: bool,
    /// Views of each refiner pass: the refiner also looks from `refine_views - 1` starts turned
    /// `refine_view_deg` off the estimate (about fixed axes), and the refined rotations that agree
    /// with the most others within 15° are averaged, with their sizes (a test-time ensemble of the
    /// network). 1: the estimate alone.
    #[serde(default = "one_pass")]
    pub refine_views: usize,
    /// How far a refiner's extra views start from the estimate, in degrees (`refine_views`).
    #[serde(default = "default_view_deg")]
    pub refine_view_deg: f64,
}

fn default_view_deg() -> f64 {
    10.0
}

fn is_estimate(s: &Stage) -> bool {
    *s == Stage::Estimate
}

fn one_pass() -> usize {
    1
}

/// One local set-abstraction level: `groups` centres, up to `group_size` neighbours each within
/// `ball_radius` (in units of the points' radius).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SaLevel {
    /// Centres (the first of the previous level's, in farthest point order).
    pub groups: usize,
    /// Neighbours per centre.
    pub group_size: usize,
    /// Ball-query radius, in units of the points' radius.
    pub ball_radius: f64,
}

/// The warm start of `flow` in tracking mode: `--flow-set warm_start=true` (the default below),
/// `--flow-set 'warm_start={"t": 0.5, "steps": 3}'`, or `warm_start=false` (off).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WarmStart {
    /// Where on the path (0 noise, 1 data) the hypotheses enter, in (0, 1).
    pub t: f64,
    /// Heun steps from `t` to 1.
    pub steps: usize,
}

impl Default for WarmStart {
    /// Entering at t = 0.6 with 1 step: 2 network evaluations per hypothesis, against the cold
    /// start's 10 (the committed 5 steps). Chosen on `suites/sequence-validation.toml`
    /// (`reports/stability.md`): rotation jitter as low as with 2 steps or t = 0.4 … 0.8.
    fn default() -> Self {
        WarmStart { t: 0.6, steps: 1 }
    }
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

impl FlowConfig {
    /// The committed model's configuration (`predictor/weights/flow.json`'s `model`).
    pub fn committed() -> Result<FlowConfig, String> {
        let meta: serde_json::Value =
            serde_json::from_str(COMMITTED_CONFIG).map_err(|e| format!("weights/flow.json: {e}"))?;
        config_from_meta(&meta).map_err(|e| format!("weights/flow.json: {e}"))
    }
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
    /// What of the training-free `geometric` fit this configuration uses, if anything: its frame,
    /// its box as a prior, the snap to its axes or its box at inference. `flow` runs only a
    /// configuration that uses none (the network alone); `geometric+flow` only one that uses it.
    pub fn uses_fit(&self) -> Option<&'static str> {
        if self.frame == Frame::Geometric {
            Some("frame = \"geometric\"")
        } else if self.prior == Prior::Geometric {
            Some("prior = \"geometric\"")
        } else if self.refine != Refine::None {
            Some("refine = \"snap\"")
        } else if !matches!(self.box_source, BoxSource::Learned | BoxSource::Cover) {
            Some("a box other than \"learned\"")
        } else {
            None
        }
    }

    /// Width of the semantic-stream input.
    pub fn semantic_dim(&self) -> usize {
        SEMANTIC_DIM + if self.prior == Prior::Geometric { PRIOR_DIM } else { 0 }
    }
}

impl FlowConfig {
    /// The architecture without any of the committed model's choices: the gravity frame, no prior,
    /// no refinement, the learned box, trigrams for unseen names. What unit tests and ablations start
    /// from; the committed model's configuration is [`FlowConfig::committed`] (there is no
    /// `Default`, so that neither is taken for the other).
    pub fn plain() -> Self {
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
            warm_start: None,
            sa2: None,
            image_px: None,
            stage: Stage::Estimate,
            refine_passes: one_pass(),
            refiner_centre: false,
            refine_views: one_pass(),
            refine_view_deg: default_view_deg(),
        }
    }
}

/// The fields `--flow-set` may change: inference settings (the others describe the trained
/// network, which a setting cannot change).
pub const INFERENCE_FIELDS: [&str; 15] = [
    "refine",
    "box",
    "snap_deg",
    "min_confidence",
    "relabel",
    "tip_ratio",
    "unseen_text",
    "steps",
    "hypotheses",
    "seed",
    "warm_start",
    "refine_passes",
    "refiner_centre",
    "refine_views",
    "refine_view_deg",
];

impl FlowConfig {
    /// Applies one `--flow-set KEY=VALUE` (an [`INFERENCE_FIELDS`] field); a refused setting
    /// changes nothing and the error names the setting.
    pub fn set_inference(&mut self, kv: &str) -> Result<(), String> {
        // Without `=`, `set_field` names the missing value.
        if let Some((key, _)) = kv.split_once('=')
            && !INFERENCE_FIELDS.contains(&key)
        {
            return Err(format!(
                "--flow-set {kv:?}: `{key}` is not an inference setting (one of {})",
                INFERENCE_FIELDS.join(", ")
            ));
        }
        // The flow's integration settings mean nothing to a regressed rotation: refused, not ignored.
        if self.rotation == RotationHead::Regression6d
            && let Some((key @ ("steps" | "hypotheses" | "warm_start"), _)) = kv.split_once('=')
        {
            return Err(format!(
                "--flow-set {kv:?}: this model regresses its rotation (`rotation = \"regression6d\"`), \
                 so `{key}` (of the SO(3) flow's integration) does not apply"
            ));
        }
        // `warm_start=true` is the default warm start; `false` none.
        let kv = match kv.split_once('=') {
            Some(("warm_start", "true")) => {
                format!("warm_start={}", serde_json::json!(WarmStart::default()))
            }
            Some(("warm_start", "false")) => "warm_start=null".to_owned(),
            _ => kv.to_owned(),
        };
        let kv = kv.as_str();
        let next: FlowConfig = crate::settings::set_field("--flow-set", &*self, kv)?;
        if next.steps == 0 || next.hypotheses == 0 || next.refine_views == 0 {
            return Err(format!("--flow-set {kv:?}: steps, hypotheses and refine_views must be at least 1"));
        }
        if !(next.refine_view_deg > 0.0 && next.refine_view_deg <= 90.0) {
            return Err(format!("--flow-set {kv:?}: refine_view_deg must be in (0, 90] degrees"));
        }
        if let Some(w) = next.warm_start
            && (!(w.t > 0.0 && w.t < 1.0) || w.steps == 0)
        {
            return Err(format!("--flow-set {kv:?}: warm_start needs 0 < t < 1 and at least 1 step"));
        }
        *self = next;
        Ok(())
    }
}

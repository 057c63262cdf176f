//! The `flow` predictor: the committed or a trained model, run on an observation (inputs, Heun
//! integration of every hypothesis, merge, refinement), and its stand-in when it cannot load.

use super::config::{
    COMMITTED_CONFIG, COMMITTED_REFINER_CONFIG, COMMITTED_REFINER_WEIGHTS, COMMITTED_WEIGHTS, FlowConfig,
    HYBRID_CONFIG, HYBRID_WEIGHTS, Relabel, RotationHead, Stage, UnseenText, WarmStart, config_from_meta,
};
use super::input::{ObjectInput, batch, drop_text, flatten, object_input, rotation_from_6d};
use super::refine::{EstimateF, refine, size_reference, up_axis_agreement};
use super::{net, so3};
use crate::{PosePredictor, PredictError, Prediction};
use candle_core::{DType, Device, Tensor};
use nalgebra::{Rotation3, Vector3};
use posebench_core::rng::Rng;
use posebench_core::{Observation, Pose, PoseEstimate, SequenceFrame};
use std::collections::BTreeMap;

/// The `flow` predictor.
pub struct FlowPredictor {
    net: net::FlowNet,
    cfg: FlowConfig,
    /// The registry id it runs under (`flow`, or `geometric+flow` for the hybrid).
    id: String,
    /// The categories the model was trained on (`flow.json`'s `categories`; empty: not known, every
    /// name counts as unseen for `unseen_text`).
    vocabulary: Vec<String>,
    /// Tracking mode with a warm start: the current sequence and each object's last estimated
    /// world rotation.
    track: Option<Track>,
    /// The network that refines this one's estimates ([`Stage::Refine`]), run `refine_passes` times.
    refiner: Option<Box<Refiner>>,
}

/// A [`Stage::Refine`] network and its configuration, and the refiner that follows it (its own
/// `refine_passes` times): a cascade, for example a wide capture range then a narrow one.
pub struct Refiner {
    net: net::FlowNet,
    cfg: FlowConfig,
    refiner: Option<Box<Refiner>>,
}

/// What `flow` keeps between the frames of one sequence.
struct Track {
    sequence: String,
    world_rotation: BTreeMap<u32, Rotation3<f64>>,
}

impl FlowPredictor {
    /// The committed model of a registry id: `flow` (the network alone, with its refiner) or
    /// `geometric+flow`.
    pub fn committed_as(id: &str) -> Result<Self, String> {
        let (weights, config, file) = match id {
            HYBRID_ID => (HYBRID_WEIGHTS, HYBRID_CONFIG, "weights/geometric-flow.json"),
            _ => (COMMITTED_WEIGHTS, COMMITTED_CONFIG, "weights/flow.json"),
        };
        let meta: serde_json::Value = serde_json::from_str(config).map_err(|e| format!("{file}: {e}"))?;
        let cfg = config_from_meta(&meta).map_err(|e| format!("{file}: {e}"))?;
        let p = Self::from_bytes(weights.to_vec(), cfg)?.with_vocabulary(vocabulary(&meta)).with_id(id);
        if id == HYBRID_ID {
            return Ok(p);
        }
        let file = "weights/flow-refiner.json";
        let meta: serde_json::Value =
            serde_json::from_str(COMMITTED_REFINER_CONFIG).map_err(|e| format!("{file}: {e}"))?;
        let cfg = config_from_meta(&meta).map_err(|e| format!("{file}: {e}"))?;
        p.with_refiner(COMMITTED_REFINER_WEIGHTS.to_vec(), cfg).map_err(|e| format!("{file}: {e}"))
    }

    /// The committed `flow` model.
    pub fn committed() -> Result<Self, String> {
        Self::committed_as("flow")
    }

    /// The same model under another registry id.
    pub fn with_id(mut self, id: &str) -> Self {
        self.id = id.to_owned();
        self
    }

    /// The configuration.
    pub fn config(&self) -> &FlowConfig {
        &self.cfg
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
        Ok(FlowPredictor { net, cfg, id: "flow".into(), vocabulary: Vec::new(), track: None, refiner: None })
    }

    /// The same model followed by a refiner (safetensors bytes and its configuration, which must be
    /// a [`Stage::Refine`] one).
    pub fn with_refiner(self, weights: Vec<u8>, cfg: FlowConfig) -> Result<Self, String> {
        self.attach(Self::from_bytes(weights, cfg)?)
    }

    /// The same model followed by `refiner`'s network, which must be a [`Stage::Refine`] one.
    fn attach(mut self, refiner: FlowPredictor) -> Result<Self, String> {
        if refiner.cfg.stage != Stage::Refine {
            return Err(
                "a refiner must be trained with `stage = \"refine\"` (this one estimates the pose itself)"
                    .into(),
            );
        }
        let FlowPredictor { net, cfg, refiner, .. } = refiner;
        self.refiner = Some(Box::new(Refiner { net, cfg, refiner }));
        Ok(self)
    }

    /// The configurations of the refiners, in the order they run.
    pub fn refiner_configs(&self) -> impl Iterator<Item = &FlowConfig> {
        std::iter::successors(self.refiner.as_deref(), |r| r.refiner.as_deref()).map(|r| &r.cfg)
    }

    /// Applies one `--flow-set KEY=VALUE` to the model's configuration, or with one `refiner.`
    /// before the key for each stage, to a refiner's (`refiner.refine_passes=2`: the passes of the
    /// refiner that follows the first refiner). The refiner's settings (`refine_passes`,
    /// `refiner_centre`, `refine_views`, `refine_view_deg`) are refused on a stage no refiner follows.
    pub fn set_inference(&mut self, kv: &str) -> Result<(), String> {
        let (mut cfg, mut next) = (&mut self.cfg, self.refiner.as_deref_mut());
        let mut rest = kv;
        while let Some(r) = rest.strip_prefix("refiner.") {
            let stage = next.ok_or_else(|| {
                format!(
                    "--flow-set {kv:?}: this model has no refiner at that stage (no `refiner/` in its folder)"
                )
            })?;
            (cfg, next, rest) = (&mut stage.cfg, stage.refiner.as_deref_mut(), r);
        }
        let of_refiner = ["refine_passes=", "refiner_centre=", "refine_views=", "refine_view_deg="];
        if of_refiner.iter().any(|k| rest.starts_with(k)) && next.is_none() {
            return Err(format!(
                "--flow-set {kv:?}: this model has no refiner (no `refiner/` in its folder)"
            ));
        }
        cfg.set_inference(rest)
            .map_err(|e| if rest == kv { e } else { format!("{e} (the refiner's setting in {kv:?})") })
    }

    /// A model around an already built network (training evaluates through this).
    pub fn from_net(net: net::FlowNet, cfg: FlowConfig) -> Self {
        FlowPredictor { net, cfg, id: "flow".into(), vocabulary: Vec::new(), track: None, refiner: None }
    }

    /// The configuration (inference settings such as `steps` may be changed).
    pub fn config_mut(&mut self) -> &mut FlowConfig {
        &mut self.cfg
    }

    /// Rotation in F, box centre in F (m) and size (m) of each input. With `warm`, every input's
    /// hypotheses start from the given rotation in F (its previous frame's estimate): at
    /// `warm.0.t` on the path from a noise draw to it, integrated with `warm.0.steps` steps.
    pub fn estimate_f(
        &self,
        inputs: &[&ObjectInput],
        rngs: &mut [Rng],
        warm: Option<(WarmStart, &[Rotation3<f64>])>,
    ) -> candle_core::Result<Vec<EstimateF>> {
        let est = estimate_f(&self.net, &self.cfg, inputs, rngs, warm)?;
        refine_cascade(self.refiner.as_deref(), &self.cfg, inputs, est)
    }
}

/// `refiner`'s passes over `est` (`owner`'s `refine_passes` of them, `owner` being the stage it
/// follows), then the passes of the refiners after it. 0 passes end the cascade there.
fn refine_cascade(
    refiner: Option<&Refiner>,
    owner: &FlowConfig,
    inputs: &[&ObjectInput],
    mut est: Vec<EstimateF>,
) -> candle_core::Result<Vec<EstimateF>> {
    let Some(r) = refiner.filter(|_| owner.refine_passes > 0) else {
        return Ok(est);
    };
    let views = view_offsets(owner.refine_views, owner.refine_view_deg);
    for _ in 0..owner.refine_passes {
        let refined = refine_pass(&r.net, &r.cfg, inputs, &est, &views)?;
        est = if owner.refiner_centre {
            refined
        } else {
            refined.into_iter().zip(&est).map(|(n, e)| (n.0, n.1, e.2, n.3)).collect()
        };
    }
    refine_cascade(r.refiner.as_deref(), &r.cfg, inputs, est)
}

/// One pass of a [`Stage::Refine`] network over estimates in F: each input is expressed in the
/// frame of its estimate's rotation, the network's residual rotation composed onto the estimate,
/// its box (in that frame) carried back to F. The confidence stays the estimate's.
///
/// With more than one of `views` (rotations applied to each estimate, the first the identity), the
/// network refines each object from every start in one batch, and the refined rotations that agree
/// with the most others within 15° are averaged (chordal mean, [`so3::merge`]), with their centres
/// and sizes.
pub fn refine_pass(
    net: &net::FlowNet,
    cfg: &FlowConfig,
    inputs: &[&ObjectInput],
    est: &[EstimateF],
    views: &[Rotation3<f64>],
) -> candle_core::Result<Vec<EstimateF>> {
    let k = views.len().max(1);
    let starts: Vec<EstimateF> = est
        .iter()
        .flat_map(|e| (0..k).map(move |j| (views.get(j).map_or(e.0, |v| e.0 * v), e.1, e.2, e.3)))
        .collect();
    let turned: Vec<ObjectInput> = inputs
        .iter()
        .flat_map(|inp| std::iter::repeat_n(*inp, k))
        .zip(&starts)
        .map(|(inp, e)| inp.in_frame(&e.0.inverse()))
        .collect();
    let refs: Vec<&ObjectInput> = turned.iter().collect();
    // The starts of a flow-head refiner (a regressing one draws none), seeded by position.
    let mut rngs: Vec<Rng> = (0..refs.len()).map(|i| Rng::for_stage(cfg.seed, i as u64, "refine")).collect();
    let residual = estimate_f(net, cfg, &refs, &mut rngs, None)?;
    let refined: Vec<EstimateF> =
        starts.iter().zip(residual).map(|(e, (r_w, _, t_w, s_w))| (e.0 * r_w, e.1, e.0 * t_w, s_w)).collect();
    if k == 1 {
        return Ok(refined);
    }
    let radius = 15f64.to_radians();
    Ok(refined
        .chunks(k)
        .map(|c| {
            let rotations: Vec<Rotation3<f64>> = c.iter().map(|e| e.0).collect();
            let (r, _) = so3::merge(&rotations, radius);
            // The views the mean is made of: those nearest the merged rotation's cluster.
            let kept: Vec<&EstimateF> = c.iter().filter(|e| so3::angle(&r, &e.0) <= radius).collect();
            let kept = if kept.is_empty() { vec![&c[0]] } else { kept };
            let mean = |f: fn(&EstimateF) -> Vector3<f64>| {
                kept.iter().map(|e| f(e)).sum::<Vector3<f64>>() / kept.len() as f64
            };
            (r, c[0].1, mean(|e| e.2), mean(|e| e.3))
        })
        .collect())
}

/// The starts of a refiner pass with `views` views: the estimate itself, then turns of `deg`
/// degrees about the six signed coordinate axes (and again, a sixth further, past six).
pub fn view_offsets(views: usize, deg: f64) -> Vec<Rotation3<f64>> {
    (0..views.max(1))
        .map(|j| {
            if j == 0 {
                return Rotation3::identity();
            }
            let axis = [Vector3::x(), Vector3::y(), Vector3::z()][(j - 1) % 3]
                * if (j - 1) % 6 < 3 { 1.0 } else { -1.0 };
            let angle = deg.to_radians() * (1.0 + ((j - 1) / 6) as f64 / 6.0);
            Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle)
        })
        .collect()
}

/// [`FlowPredictor::estimate_f`] of a network and configuration (what training validates with).
pub fn estimate_f(
    net: &net::FlowNet,
    cfg: &FlowConfig,
    inputs: &[&ObjectInput],
    rngs: &mut [Rng],
    warm: Option<(WarmStart, &[Rotation3<f64>])>,
) -> candle_core::Result<Vec<EstimateF>> {
    let dev = Device::Cpu;
    let n = inputs.len();
    let z = net.encode(&batch(inputs), &dev)?;
    let (dt, ls) = net.box_heads(&z)?;
    let (dt, ls) = (net::rows(&dt)?, net::rows(&ls)?);
    let rotations: Vec<(Rotation3<f64>, f64)> = match cfg.rotation {
        RotationHead::Regression6d => {
            net::rows(&net.rotation_6d(&z)?)?.iter().map(|v| (rotation_from_6d(v), 1.0)).collect()
        }
        RotationHead::Flow => {
            let k = cfg.hypotheses.max(1);
            let idx: Vec<u32> = (0..n as u32).flat_map(|i| std::iter::repeat_n(i, k)).collect();
            let zr = z.index_select(&Tensor::from_vec(idx, n * k, &dev)?, 0)?;
            let mut rs: Vec<Rotation3<f64>> = rngs
                .iter_mut()
                .enumerate()
                .flat_map(|(i, rng)| {
                    (0..k)
                        .map(|_| {
                            let r0 = so3::uniform(rng);
                            match warm {
                                Some((w, from)) => so3::path_point(cfg.path, &r0, &from[i], w.t).0,
                                None => r0,
                            }
                        })
                        .collect::<Vec<_>>()
                })
                .collect();
            let (t0, steps) = match warm {
                Some((w, _)) => (w.t, w.steps.max(1)),
                None => (0.0, cfg.steps.max(1)),
            };
            let h = (1.0 - t0) / steps as f64;
            let mut err = None;
            let mut field = |batch: &[Rotation3<f64>], t: f64| -> Vec<Vector3<f64>> {
                let out = flatten(batch, &dev)
                    .and_then(|r| net.velocity(&zr, &r, &Tensor::full(t as f32, batch.len(), &dev)?))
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
                rs = so3::heun_steps(&rs, t0 + s as f64 * h, h, &mut field);
            }
            if let Some(e) = err {
                return Err(e);
            }
            let up_axis = cfg.relabel == Relabel::UpAxis;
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
                + Vector3::new(f64::from(dt[i][0]), f64::from(dt[i][1]), f64::from(dt[i][2])) * inp.radius_m;
            let s = Vector3::new(f64::from(ls[i][0]), f64::from(ls[i][1]), f64::from(ls[i][2]))
                .map(|x| x.clamp(-5.0, 5.0).exp())
                .component_mul(&size_reference(inp));
            refine(cfg, inp, (rotations[i].0, rotations[i].1, t, s))
        })
        .collect())
}

/// The registry id of the hybrid.
pub const HYBRID_ID: &str = "geometric+flow";

/// Stands in for `flow` (or `geometric+flow`) when its weights cannot be loaded: every object fails
/// with the reason.
pub struct Unavailable(pub String, pub &'static str);

impl PosePredictor for Unavailable {
    fn id(&self) -> &str {
        self.1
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
        Err(e) => Box::new(Unavailable(e, "flow")),
    }
}

/// The registry's `geometric+flow`: the committed hybrid, or [`Unavailable`] with the reason.
pub fn build_hybrid() -> Box<dyn PosePredictor> {
    match FlowPredictor::committed_as(HYBRID_ID) {
        Ok(p) => Box::new(p),
        Err(e) => Box::new(Unavailable(e, HYBRID_ID)),
    }
}

/// The registry's `flow` with settings: the model of `model_dir` (else the committed one) with each
/// `--flow-set` applied in order. A configuration that uses the geometric fit is refused: it runs
/// as `geometric+flow`.
pub fn configure(settings: &crate::settings::Settings) -> Result<Box<dyn PosePredictor>, String> {
    configure_as("flow", settings)
}

/// The registry's `geometric+flow` with settings; a configuration that does not use the fit is
/// refused (it is the network alone: `flow`).
pub fn configure_hybrid(settings: &crate::settings::Settings) -> Result<Box<dyn PosePredictor>, String> {
    configure_as(HYBRID_ID, settings)
}

fn configure_as(
    id: &'static str,
    settings: &crate::settings::Settings,
) -> Result<Box<dyn PosePredictor>, String> {
    let mut p = match &settings.model_dir {
        Some(dir) => load_dir(dir)?.with_id(id),
        None => FlowPredictor::committed_as(id)?,
    };
    for kv in &settings.set {
        p.set_inference(kv)?;
    }
    let what = settings
        .model_dir
        .as_ref()
        .map_or_else(|| "the committed model".to_owned(), |d| d.display().to_string());
    match (id, p.config().uses_fit().or_else(|| p.refiner_configs().find_map(FlowConfig::uses_fit))) {
        ("flow", Some(uses)) => Err(format!(
            "--predictor flow is the network alone, but {what} (with its settings) uses the geometric fit ({uses}): run it as --predictor {HYBRID_ID}"
        )),
        (HYBRID_ID, None) => Err(format!(
            "--predictor {HYBRID_ID} refines the geometric fit, but {what} (with its settings) does not use it: run it as --predictor flow"
        )),
        _ => Ok(Box::new(p)),
    }
}

/// A model trained by `posebench train` (`DIR/flow.safetensors` and `DIR/flow.json`), with the
/// refiner in `DIR/refiner/` (another training's folder, of a [`Stage::Refine`] model) when there
/// is one, and the refiner after that one in `DIR/refiner/refiner/`, and so on.
pub fn load_dir(dir: &std::path::Path) -> Result<FlowPredictor, String> {
    let p = load_cascade(dir)?;
    if p.cfg.stage == Stage::Refine {
        return Err(format!(
            "{}: this model refines another's estimates (`stage = \"refine\"`): put it in that model's folder as `refiner/`",
            dir.display()
        ));
    }
    Ok(p)
}

/// One folder's network with the refiners of its `refiner/` folders attached.
fn load_cascade(dir: &std::path::Path) -> Result<FlowPredictor, String> {
    let p = load_one(dir)?;
    let sub = dir.join("refiner");
    if !sub.exists() {
        return Ok(p);
    }
    p.attach(load_cascade(&sub)?).map_err(|e| format!("{}: {e}", sub.display()))
}

/// One folder's network.
fn load_one(dir: &std::path::Path) -> Result<FlowPredictor, String> {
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
        &self.id
    }

    fn predict(&mut self, obs: &Observation) -> Vec<Prediction> {
        self.predict_warm(obs, &BTreeMap::new())
    }

    /// Without `warm_start`, each frame alone. With it, the objects estimated in the sequence's
    /// previous frames start from their last estimate; the others (and every object of frame 0)
    /// from noise.
    fn predict_frame(&mut self, obs: &Observation, frame: &SequenceFrame) -> Vec<Prediction> {
        if self.cfg.warm_start.is_none() {
            return self.predict(obs);
        }
        let fresh =
            frame.frame_index == 0 || self.track.as_ref().is_none_or(|t| t.sequence != frame.sequence);
        if fresh {
            self.track = Some(Track { sequence: frame.sequence.clone(), world_rotation: BTreeMap::new() });
        }
        let camera_from_world = obs.world_from_camera.inverse().rotation;
        let priors: BTreeMap<u32, Rotation3<f64>> = self
            .track
            .as_ref()
            .map(|t| t.world_rotation.iter().map(|(id, r)| (*id, camera_from_world * r)).collect())
            .unwrap_or_default();
        let out = self.predict_warm(obs, &priors);
        if let Some(t) = self.track.as_mut() {
            for e in out.iter().flatten() {
                t.world_rotation
                    .insert(e.instance_id, obs.world_from_camera.rotation * e.camera_from_object.rotation);
            }
        }
        out
    }
}

impl FlowPredictor {
    /// Every queried object of `obs`, those with a prior rotation (camera frame, by instance) warm
    /// started from it (`cfg.warm_start`), the rest from noise.
    fn predict_warm(&mut self, obs: &Observation, priors: &BTreeMap<u32, Rotation3<f64>>) -> Vec<Prediction> {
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
        let rng_of = |id: u32| {
            Rng::for_stage(self.cfg.seed, u64::from(id), &format!("flow/{}/{}", obs.scene_id, obs.view))
        };
        // The objects that run, split by how they start: (query index, input, prior in F).
        let warm = self.cfg.warm_start;
        let mut cold: Vec<(usize, &ObjectInput)> = Vec::new();
        let mut hot: Vec<(usize, &ObjectInput, Rotation3<f64>)> = Vec::new();
        for (i, (q, inp)) in obs.objects.iter().zip(&inputs).enumerate() {
            let Ok(inp) = inp else { continue };
            match (warm, priors.get(&q.instance_id)) {
                (Some(_), Some(r)) => hot.push((i, inp, inp.f_from_camera * r)),
                _ => cold.push((i, inp)),
            }
        }
        let mut estimates: BTreeMap<usize, EstimateF> = BTreeMap::new();
        let mut run = |group: Vec<usize>,
                       ins: Vec<&ObjectInput>,
                       start: Option<(WarmStart, Vec<Rotation3<f64>>)>| {
            if ins.is_empty() {
                return Ok(());
            }
            let mut rngs: Vec<Rng> = group.iter().map(|&i| rng_of(obs.objects[i].instance_id)).collect();
            let est = self.estimate_f(&ins, &mut rngs, start.as_ref().map(|(w, r)| (*w, r.as_slice())))?;
            estimates.extend(group.into_iter().zip(est));
            Ok::<(), candle_core::Error>(())
        };
        let result = run(cold.iter().map(|c| c.0).collect(), cold.iter().map(|c| c.1).collect(), None)
            .and_then(|()| {
                let start = warm.map(|w| (w, hot.iter().map(|h| h.2).collect()));
                run(hot.iter().map(|h| h.0).collect(), hot.iter().map(|h| h.1).collect(), start)
            });
        if let Err(e) = result {
            return obs
                .objects
                .iter()
                .map(|q| {
                    Err(PredictError::Failed { instance_id: q.instance_id, message: format!("network: {e}") })
                })
                .collect();
        }
        obs.objects
            .iter()
            .zip(inputs)
            .enumerate()
            .map(|(i, (q, inp))| {
                let inp = inp?;
                let (r_f, conf, t_f, size) = estimates.remove(&i).ok_or_else(|| PredictError::Failed {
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

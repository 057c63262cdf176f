//! Training the flow model on samples the harness generates (train-split categories only):
//! uniform random starts, symmetry-aware targets, several (t, R0) draws per encoded object, plain MSE
//! on the body-frame velocity, plus translation and log-size regression. Deterministic given the seed
//! (weights are initialised from `posebench_core::rng`, batches and draws too).

use super::config::{FlowConfig, RotationHead, Stage};
use super::input::{ObjectInput, batch, flatten};
use super::net::{FlowNet, mse, rows};
use super::so3::{self, PathKind};
use candle_core::{DType, Device, Result, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use nalgebra::{Rotation3, Vector3};
use posebench_core::SymLabel;
use posebench_core::rng::Rng;
use serde::{Deserialize, Serialize};

/// One training object: the network input and its ground truth in the frame F.
#[derive(Clone, Debug)]
pub struct TrainSample {
    /// Network input.
    pub input: ObjectInput,
    /// `F_from_object` rotation.
    pub rotation_f: Rotation3<f64>,
    /// Box centre in F, m.
    pub centre_f_m: Vector3<f64>,
    /// Box size, m.
    pub size_m: Vector3<f64>,
    /// Symmetry label.
    pub symmetry: SymLabel,
    /// Category (for reports).
    pub category: String,
}

/// Optimisation settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Optimiser steps.
    pub steps: usize,
    /// Objects per batch.
    pub batch: usize,
    /// (t, R0) draws per object.
    pub draws: usize,
    /// AdamW learning rate (decayed ×0.1 over the last fifth).
    pub lr: f64,
    /// Seed of initialisation, batches and draws.
    pub seed: u64,
    /// Share of the objects of each batch whose text features are zeroed (0 when absent), so that the
    /// network also learns to work from shape and colour alone — what `unseen_text = "drop"` gives it
    /// for a category name it was not trained on. Drawn from a stream of its own: 0 leaves every
    /// other draw, and so the weights, as without it.
    #[serde(default)]
    pub text_dropout: f64,
    /// Share of the data set's training objects trained on (1 when absent): a seeded draw of that
    /// many objects, the same for every training of this seed (the data-scale ablation).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub data_fraction: f64,
    /// Categories of the data set whose objects are left out of training and of its validation
    /// error (category-level validation on one data cache). Unlike `[data] holdout_categories`, which
    /// keeps them out of the generated scenes, their objects still stand in the scenes as clutter.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub leave_out_categories: Vec<String>,
    /// For a [`Stage::Refine`] model (0 and refused otherwise): the largest rotation between the
    /// estimate it is trained to refine and the truth, degrees. Each step turns every object's
    /// working frame into a simulated estimate, the truth turned about a uniform axis by a uniform
    /// angle up to this.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub perturb_deg: f64,
    /// Weight of the rotation term in the loss (1 when absent): the loss is `rotation_weight · L_R +
    /// L_t + L_s`. A refiner's rotation residuals are small (≈ 0.22 θ² per 6-D component), so at weight
    /// 1 its centre and size terms outweigh its rotation term many times over in the shared encoder.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub rotation_weight: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// `s` seen from a simulated estimate of its rotation: the truth turned about a uniform axis by a
/// uniform angle up to `max_deg`, the input and targets expressed in that estimate's frame (what a
/// [`Stage::Refine`] network is trained and validated on).
pub fn perturbed(s: &TrainSample, rng: &mut Rng, max_deg: f64) -> TrainSample {
    let axis = nalgebra::Unit::new_normalize(so3::uniform(rng) * Vector3::z());
    let angle = rng.range(0.0, max_deg.to_radians());
    let estimate = s.rotation_f * Rotation3::from_axis_angle(&axis, angle);
    let w_from_f = estimate.inverse();
    TrainSample {
        input: s.input.in_frame(&w_from_f),
        rotation_f: w_from_f * s.rotation_f,
        centre_f_m: w_from_f * s.centre_f_m,
        size_m: s.size_m,
        symmetry: s.symmetry,
        category: s.category.clone(),
    }
}

fn one() -> f64 {
    1.0
}

fn is_one(x: &f64) -> bool {
    *x == 1.0
}

/// One point of the training curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// Step.
    pub step: usize,
    /// Total loss.
    pub loss: f64,
    /// Rotation loss (flow velocity MSE, or 6-D MSE).
    pub rotation_loss: f64,
    /// Translation MSE (radii²).
    pub translation_loss: f64,
    /// Log-size MSE.
    pub size_loss: f64,
}

/// Initialises every variable deterministically (Kaiming-uniform weights, uniform biases), by name.
pub fn init_deterministic(varmap: &VarMap, seed: u64) -> Result<()> {
    let data = varmap.data().lock().map_err(|_| candle_core::Error::Msg("var map poisoned".into()))?;
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    for name in names {
        let var = &data[name];
        let dims = var.dims().to_vec();
        let fan_in = if dims.len() == 2 { dims[1] } else { dims[0] };
        let bound = if name.ends_with("weight") {
            (6.0 / fan_in as f64).sqrt()
        } else {
            1.0 / (fan_in as f64).sqrt()
        };
        let mut rng = Rng::for_stage(seed, 0, name);
        let n: usize = dims.iter().product();
        let v: Vec<f32> = (0..n).map(|_| rng.range(-bound, bound) as f32).collect();
        var.set(&Tensor::from_vec(v, dims.as_slice(), var.device())?)?;
    }
    Ok(())
}

/// A fresh, deterministically initialised model.
pub fn fresh(cfg: &FlowConfig, seed: u64) -> Result<(VarMap, FlowNet)> {
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
    let net = FlowNet::new(cfg, vb)?;
    init_deterministic(&varmap, seed)?;
    Ok((varmap, net))
}

fn six(r: &Rotation3<f64>) -> [f32; 6] {
    let m = r.matrix();
    [m[(0, 0)], m[(1, 0)], m[(2, 0)], m[(0, 1)], m[(1, 1)], m[(2, 1)]].map(|x| x as f32)
}

/// Adam with decoupled weight decay — the arithmetic of `candle_nn::AdamW`, whose moments are
/// private — over the named variables of a [`VarMap`], so that a checkpoint can save and restore
/// the moments and a resumed training continues bit for bit.
pub struct Adam {
    /// (name, variable, first moment, second moment), sorted by name.
    vars: Vec<(String, Var, Var, Var)>,
    step_t: usize,
    lr: f64,
    weight_decay: f64,
}

impl Adam {
    const BETA1: f64 = 0.9;
    const BETA2: f64 = 0.999;
    const EPS: f64 = 1e-8;

    /// Fresh moments for every variable of `varmap`.
    pub fn new(varmap: &VarMap, lr: f64, weight_decay: f64) -> Result<Self> {
        let data = varmap.data().lock().map_err(|_| candle_core::Error::Msg("var map poisoned".into()))?;
        let mut vars = Vec::new();
        for (name, var) in data.iter() {
            let (shape, dtype, dev) = (var.shape(), var.dtype(), var.device());
            vars.push((
                name.clone(),
                var.clone(),
                Var::zeros(shape, dtype, dev)?,
                Var::zeros(shape, dtype, dev)?,
            ));
        }
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(Adam { vars, step_t: 0, lr, weight_decay })
    }

    /// One step on the gradients of `loss`.
    pub fn backward_step(&mut self, loss: &Tensor) -> Result<()> {
        let grads = loss.backward()?;
        self.step_t += 1;
        let (lr, b1, b2) = (self.lr, Self::BETA1, Self::BETA2);
        let scale_m = 1f64 / (1f64 - b1.powi(self.step_t as i32));
        let scale_v = 1f64 / (1f64 - b2.powi(self.step_t as i32));
        for (_, theta, m, v) in &self.vars {
            let Some(g) = grads.get(theta) else { continue };
            let next_m = ((m.as_tensor() * b1)? + (g * (1.0 - b1))?)?;
            let next_v = ((v.as_tensor() * b2)? + (g.sqr()? * (1.0 - b2))?)?;
            let m_hat = (&next_m * scale_m)?;
            let v_hat = (&next_v * scale_v)?;
            let next_theta = (theta.as_tensor() * (1f64 - lr * self.weight_decay))?;
            let adjusted = (m_hat / (v_hat.sqrt()? + Self::EPS)?)?;
            let next_theta = (next_theta - (adjusted * lr)?)?;
            m.set(&next_m)?;
            v.set(&next_v)?;
            theta.set(&next_theta)?;
        }
        Ok(())
    }

    /// Sets the learning rate.
    pub fn set_learning_rate(&mut self, lr: f64) {
        self.lr = lr;
    }

    /// The variables and both moments, by name (`NAME`, `adam.m.NAME`, `adam.v.NAME`).
    pub fn tensors(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::with_capacity(self.vars.len() * 3);
        for (name, var, m, v) in &self.vars {
            out.push((name.clone(), var.as_tensor().clone()));
            out.push((format!("adam.m.{name}"), m.as_tensor().clone()));
            out.push((format!("adam.v.{name}"), v.as_tensor().clone()));
        }
        out
    }

    /// Restores what [`Adam::tensors`] saved; a missing or misshapen tensor is an error naming it.
    pub fn restore(
        &mut self,
        saved: &std::collections::HashMap<String, Tensor>,
        step_t: usize,
    ) -> Result<()> {
        for (name, var, m, v) in &self.vars {
            for (key, target) in
                [(name.clone(), var), (format!("adam.m.{name}"), m), (format!("adam.v.{name}"), v)]
            {
                let t = saved
                    .get(&key)
                    .ok_or_else(|| candle_core::Error::Msg(format!("checkpoint lacks `{key}`")))?;
                if t.dims() != target.dims() {
                    return Err(candle_core::Error::Msg(format!(
                        "checkpoint `{key}` is {:?}, the model's is {:?}",
                        t.dims(),
                        target.dims()
                    )));
                }
                target.set(t)?;
            }
        }
        self.step_t = step_t;
        Ok(())
    }
}

/// Where a training stands between steps: everything but the variables and moments (which
/// [`Adam::tensors`] gives), so that a checkpoint of both resumes it exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Steps done.
    pub step: usize,
    /// The batch and draw stream's state.
    pub rng: u64,
    /// The text-dropout stream's state.
    pub text_rng: u64,
    /// Sums of the four losses since the last curve point, and their count.
    pub acc: [f64; 4],
    /// Steps in `acc`.
    pub acc_n: usize,
    /// The curve so far.
    pub curve: Vec<CurvePoint>,
    /// The validation curve so far (filled by the caller: [`Trainer::state_mut`]).
    pub validation: Vec<ValidationPoint>,
}

/// One point of the validation curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ValidationPoint {
    /// Step.
    pub step: usize,
    /// Mean symmetry-aware rotation error on the validation samples, degrees.
    pub rotation_err_deg: f64,
}

/// Seconds spent in each part of a step (the training loop's profile).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepProfile {
    /// Drawing the batch and assembling its inputs and targets.
    pub batch_s: f64,
    /// Forward pass and loss.
    pub forward_s: f64,
    /// Backward pass and optimiser update.
    pub backward_s: f64,
}

/// A training in progress: the model, its optimiser and its [`TrainState`]; one
/// [`Trainer::step`] at a time, checkpointed and resumed by the caller.
pub struct Trainer<'a> {
    net: &'a FlowNet,
    cfg: &'a FlowConfig,
    samples: &'a [TrainSample],
    tc: &'a TrainConfig,
    opt: Adam,
    rng: Rng,
    text_rng: Rng,
    state: TrainState,
    /// Time in each part of the steps run by this process.
    pub profile: StepProfile,
}

impl<'a> Trainer<'a> {
    /// A training from step 0 of the model in `varmap`.
    pub fn new(
        varmap: &VarMap,
        net: &'a FlowNet,
        cfg: &'a FlowConfig,
        samples: &'a [TrainSample],
        tc: &'a TrainConfig,
    ) -> Result<Self> {
        if samples.is_empty() {
            return Err(candle_core::Error::Msg("no training samples".into()));
        }
        let rng = Rng::for_stage(tc.seed, 1, "train");
        let text_rng = Rng::for_stage(tc.seed, 2, "text_dropout");
        let state = TrainState {
            step: 0,
            rng: rng.state(),
            text_rng: text_rng.state(),
            acc: [0.0; 4],
            acc_n: 0,
            curve: Vec::new(),
            validation: Vec::new(),
        };
        Ok(Trainer {
            net,
            cfg,
            samples,
            tc,
            opt: Adam::new(varmap, tc.lr, 1e-4)?,
            rng,
            text_rng,
            state,
            profile: StepProfile::default(),
        })
    }

    /// Continues from a checkpoint ([`load_checkpoint`]): its state, variables and moments.
    pub fn resume(&mut self, cp: Checkpoint) -> Result<()> {
        self.opt.restore(&cp.tensors, cp.state.step)?;
        self.rng = Rng::from_state(cp.state.rng);
        self.text_rng = Rng::from_state(cp.state.text_rng);
        self.state = cp.state;
        Ok(())
    }

    /// The state to save with [`Adam::tensors`] of [`Trainer::checkpoint`].
    pub fn checkpoint(&self) -> (TrainState, Vec<(String, Tensor)>) {
        let mut state = self.state.clone();
        state.rng = self.rng.state();
        state.text_rng = self.text_rng.state();
        (state, self.opt.tensors())
    }

    /// Steps done.
    pub fn step_count(&self) -> usize {
        self.state.step
    }

    /// Whether every step of the configuration is done.
    pub fn done(&self) -> bool {
        self.state.step >= self.tc.steps
    }

    /// The state (its curves).
    pub fn state(&self) -> &TrainState {
        &self.state
    }

    /// The state, for adding validation points.
    pub fn state_mut(&mut self) -> &mut TrainState {
        &mut self.state
    }

    /// One optimiser step; returns the curve point when one is due (every 25 steps and the last).
    pub fn step(&mut self) -> Result<Option<CurvePoint>> {
        let (tc, cfg, samples, net) = (self.tc, self.cfg, self.samples, self.net);
        let dev = Device::Cpu;
        let step = self.state.step;
        // The learning rate is a function of the step (×0.1 over the last fifth), so a resumed
        // training has the same schedule.
        self.opt.set_learning_rate(if step >= tc.steps * 4 / 5 { tc.lr * 0.1 } else { tc.lr });
        let t0 = std::time::Instant::now();
        let rng = &mut self.rng;
        let idx: Vec<usize> = (0..tc.batch).map(|_| rng.below(samples.len())).collect();
        let turned: Vec<TrainSample>;
        let chosen: Vec<&TrainSample> = if cfg.stage == Stage::Refine {
            turned = idx.iter().map(|&i| perturbed(&samples[i], rng, tc.perturb_deg)).collect();
            turned.iter().collect()
        } else {
            idx.iter().map(|&i| &samples[i]).collect()
        };
        let inputs: Vec<&ObjectInput> = chosen.iter().map(|s| &s.input).collect();
        let mut encoder_batch = batch(&inputs);
        if tc.text_dropout > 0.0 {
            // One draw per object, in batch order; the batch's rows are the objects' semantic features.
            for row in encoder_batch.semantic.chunks_mut(cfg.semantic_dim()) {
                if self.text_rng.chance(tc.text_dropout) {
                    super::input::drop_text(row);
                }
            }
        }
        let dt_target: Vec<f32> = chosen
            .iter()
            .flat_map(|s| {
                let d = (s.centre_f_m - s.input.prior.centre_f_m) / s.input.radius_m;
                [d.x as f32, d.y as f32, d.z as f32]
            })
            .collect();
        let ls_target: Vec<f32> = chosen
            .iter()
            .flat_map(|s| {
                let t = super::refine::size_target(&s.input, &s.rotation_f, &s.size_m)
                    .component_div(&super::refine::size_reference(&s.input))
                    .map(|x| x.max(1e-3).ln() as f32);
                [t.x, t.y, t.z]
            })
            .collect();
        let n = chosen.len();
        let k = tc.draws.max(1);
        // The flow head's path draws (before the forward pass: they depend only on the batch).
        let mut draws = None;
        if cfg.rotation == RotationHead::Flow {
            let mut rs = Vec::with_capacity(n * k);
            let mut ts = Vec::with_capacity(n * k);
            let mut vs = Vec::with_capacity(n * k * 3);
            for s in &chosen {
                for _ in 0..k {
                    let t = rng.range(0.0, 1.0);
                    let r0 = so3::uniform(rng);
                    let r1 = so3::symmetric_target(&s.symmetry, &r0, &s.rotation_f);
                    let (rt, v) = so3::path_point(cfg.path, &r0, &r1, t);
                    rs.push(rt);
                    ts.push(t as f32);
                    vs.extend([v.x as f32, v.y as f32, v.z as f32]);
                }
            }
            draws = Some((rs, ts, vs));
        }
        let t1 = std::time::Instant::now();
        let z = net.encode(&encoder_batch, &dev)?;
        let (dt, ls) = net.box_heads(&z)?;
        let l_t = mse(&dt, &Tensor::from_vec(dt_target, (n, 3), &dev)?)?;
        let l_s = mse(&ls, &Tensor::from_vec(ls_target, (n, 3), &dev)?)?;
        let l_r = match (cfg.rotation, draws) {
            (RotationHead::Flow, Some((rs, ts, vs))) => {
                let idx: Vec<u32> = (0..n as u32).flat_map(|i| std::iter::repeat_n(i, k)).collect();
                let zr = z.index_select(&Tensor::from_vec(idx, n * k, &dev)?, 0)?;
                let v_pred = net.velocity(&zr, &flatten(&rs, &dev)?, &Tensor::from_vec(ts, n * k, &dev)?)?;
                mse(&v_pred, &Tensor::from_vec(vs, (n * k, 3), &dev)?)?
            }
            _ => {
                let pred = net.rotation_6d(&z)?;
                let values = rows(&pred)?;
                let target: Vec<f32> = chosen
                    .iter()
                    .zip(&values)
                    .flat_map(|(s, v)| {
                        six(&so3::symmetric_target(
                            &s.symmetry,
                            &super::input::rotation_from_6d(v),
                            &s.rotation_f,
                        ))
                    })
                    .collect();
                mse(&pred, &Tensor::from_vec(target, (n, 6), &dev)?)?
            }
        };
        let loss = (((&l_r * tc.rotation_weight)? + &l_t)? + &l_s)?;
        let t2 = std::time::Instant::now();
        self.opt.backward_step(&loss)?;
        let vals = [
            loss.to_scalar::<f32>()?,
            l_r.to_scalar::<f32>()?,
            l_t.to_scalar::<f32>()?,
            l_s.to_scalar::<f32>()?,
        ];
        self.profile.batch_s += (t1 - t0).as_secs_f64();
        self.profile.forward_s += (t2 - t1).as_secs_f64();
        self.profile.backward_s += t2.elapsed().as_secs_f64();
        for (a, v) in self.state.acc.iter_mut().zip(vals) {
            *a += f64::from(v);
        }
        self.state.acc_n += 1;
        self.state.step += 1;
        let step = self.state.step;
        if step.is_multiple_of(25) || step == tc.steps {
            let m = self.state.acc.map(|a| a / self.state.acc_n as f64);
            let p =
                CurvePoint { step, loss: m[0], rotation_loss: m[1], translation_loss: m[2], size_loss: m[3] };
            self.state.curve.push(p.clone());
            self.state.acc = [0.0; 4];
            self.state.acc_n = 0;
            return Ok(Some(p));
        }
        Ok(None)
    }
}

/// A saved training: its state, and its variables and moments by name.
pub struct Checkpoint {
    /// Where the training stood.
    pub state: TrainState,
    tensors: std::collections::HashMap<String, Tensor>,
}

/// Writes `DIR/checkpoint/` (`tensors.safetensors`, `state.json`) atomically: into
/// `checkpoint.tmp`, then renamed over the previous one.
pub fn save_checkpoint(dir: &std::path::Path, trainer: &Trainer) -> std::result::Result<(), String> {
    let (state, tensors) = trainer.checkpoint();
    let e = |p: &std::path::Path, e: &dyn std::fmt::Display| format!("{}: {e}", p.display());
    let tmp = dir.join("checkpoint.tmp");
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(|x| e(&tmp, &x))?;
    let map: std::collections::HashMap<String, Tensor> = tensors.into_iter().collect();
    let p = tmp.join("tensors.safetensors");
    candle_core::safetensors::save(&map, &p).map_err(|x| e(&p, &x))?;
    let p = tmp.join("state.json");
    let json = serde_json::to_vec(&state).map_err(|x| e(&p, &x))?;
    crate::files::write_atomic(&p, &json).map_err(|x| e(&p, &x))?;
    let (current, old) = (dir.join("checkpoint"), dir.join("checkpoint.old"));
    let _ = std::fs::remove_dir_all(&old);
    if current.exists() {
        std::fs::rename(&current, &old).map_err(|x| e(&current, &x))?;
    }
    std::fs::rename(&tmp, &current).map_err(|x| e(&tmp, &x))?;
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

/// Reads `DIR/checkpoint/` (or, if a save was cut off between its two renames, `checkpoint.old`).
pub fn load_checkpoint(dir: &std::path::Path) -> std::result::Result<Checkpoint, String> {
    let current = dir.join("checkpoint");
    let cp = if current.exists() { current } else { dir.join("checkpoint.old") };
    let p = cp.join("state.json");
    let state: TrainState = std::fs::read(&p)
        .map_err(|x| format!("{}: cannot read: {x}", p.display()))
        .and_then(|b| serde_json::from_slice(&b).map_err(|x| format!("{}: {x}", p.display())))?;
    let p = cp.join("tensors.safetensors");
    let tensors =
        candle_core::safetensors::load(&p, &Device::Cpu).map_err(|x| format!("{}: {x}", p.display()))?;
    Ok(Checkpoint { state, tensors })
}

/// Trains `net` (whose variables are in `varmap`) on `samples` from step 0 to the end, in one go;
/// `on_log` sees the curve every 25 steps.
pub fn train(
    varmap: &VarMap,
    net: &FlowNet,
    cfg: &FlowConfig,
    samples: &[TrainSample],
    tc: &TrainConfig,
    on_log: &mut dyn FnMut(&CurvePoint),
) -> Result<Vec<CurvePoint>> {
    let mut trainer = Trainer::new(varmap, net, cfg, samples, tc)?;
    while !trainer.done() {
        if let Some(p) = trainer.step()? {
            on_log(&p);
        }
    }
    Ok(trainer.state.curve)
}

/// Mean symmetry-aware rotation error (degrees) of a predictor's estimates on samples.
pub fn rotation_error_deg(
    net: &FlowNet,
    cfg: &FlowConfig,
    samples: &[TrainSample],
    seed: u64,
) -> Result<f64> {
    let mut total = 0.0;
    for (i, chunk) in samples.chunks(32).enumerate() {
        let inputs: Vec<&ObjectInput> = chunk.iter().map(|s| &s.input).collect();
        let mut rngs: Vec<Rng> =
            (0..chunk.len()).map(|j| Rng::for_stage(seed, (i * 32 + j) as u64, "eval")).collect();
        let est = super::predictor::estimate_f(net, cfg, &inputs, &mut rngs, None)?;
        for (s, (r, _, _, _)) in chunk.iter().zip(est) {
            let t = so3::symmetric_target(&s.symmetry, &r, &s.rotation_f);
            total += so3::angle(&r, &t).to_degrees();
        }
    }
    Ok(total / samples.len().max(1) as f64)
}

/// Mean symmetry-aware rotation error (degrees) of the identity on samples: for a refiner's
/// validation objects ([`perturbed`]), the error of the estimates it is given.
pub fn identity_error_deg(samples: &[TrainSample]) -> f64 {
    let id = Rotation3::identity();
    let total: f64 = samples
        .iter()
        .map(|s| so3::angle(&id, &so3::symmetric_target(&s.symmetry, &id, &s.rotation_f)).to_degrees())
        .sum();
    total / samples.len().max(1) as f64
}

/// Loss at the path kind (for tests).
pub fn path_name(p: PathKind) -> &'static str {
    match p {
        PathKind::Geodesic => "geodesic",
        PathKind::Paper => "paper",
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use candle_nn::{AdamW, Optimizer, ParamsAdamW};

    #[test]
    fn adam_takes_the_steps_of_candles_adamw_bit_for_bit() {
        let cfg = FlowConfig { points: 64, groups: 16, group_size: 8, ..FlowConfig::plain() };
        let x = Tensor::from_vec(
            (0..32 * 3).map(|i| (i as f32 * 0.37).sin()).collect::<Vec<_>>(),
            (32, 3),
            &Device::Cpu,
        )
        .unwrap();
        let loss_of = |net: &FlowNet| {
            let h = net.box_heads(
                &Tensor::cat(&[&x; 43], 1).unwrap().narrow(1, 0, super::super::net::Z_DIM).unwrap(),
            );
            let (t, s) = h.unwrap();
            ((t.sqr().unwrap().mean_all().unwrap()) + s.sqr().unwrap().mean_all().unwrap()).unwrap()
        };
        let (vm_a, net_a) = fresh(&cfg, 3).unwrap();
        let (vm_b, net_b) = fresh(&cfg, 3).unwrap();
        let mut ours = Adam::new(&vm_a, 1e-3, 1e-4).unwrap();
        let mut theirs =
            AdamW::new(vm_b.all_vars(), ParamsAdamW { lr: 1e-3, weight_decay: 1e-4, ..Default::default() })
                .unwrap();
        for _ in 0..3 {
            ours.backward_step(&loss_of(&net_a)).unwrap();
            theirs.backward_step(&loss_of(&net_b)).unwrap();
        }
        let (a, b) = (vm_a.data().lock().unwrap(), vm_b.data().lock().unwrap());
        for (name, v) in a.iter() {
            let (x, y) = (
                v.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
                b[name].flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            );
            assert!(x == y, "{name} differs");
        }
    }
}

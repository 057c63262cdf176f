//! Training the flow model on samples the harness generates (train-split categories only):
//! uniform random starts, symmetry-aware targets, several (t, R0) draws per encoded object, plain MSE
//! on the body-frame velocity, plus translation and log-size regression. Deterministic given the seed
//! (weights are initialised from `posebench_core::rng`, batches and draws too).

use super::config::{FlowConfig, RotationHead};
use super::input::{ObjectInput, batch, flatten};
use super::net::{FlowNet, mse, rows};
use super::so3::{self, PathKind};
use candle_core::{DType, Device, Result, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, VarBuilder, VarMap};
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

/// Trains `net` (whose variables are in `varmap`) on `samples`; `on_log` sees the curve every 25 steps.
pub fn train(
    varmap: &VarMap,
    net: &FlowNet,
    cfg: &FlowConfig,
    samples: &[TrainSample],
    tc: &TrainConfig,
    on_log: &mut dyn FnMut(&CurvePoint),
) -> Result<Vec<CurvePoint>> {
    let dev = Device::Cpu;
    if samples.is_empty() {
        return Err(candle_core::Error::Msg("no training samples".into()));
    }
    let mut opt =
        AdamW::new(varmap.all_vars(), ParamsAdamW { lr: tc.lr, weight_decay: 1e-4, ..Default::default() })?;
    let mut rng = Rng::for_stage(tc.seed, 1, "train");
    let mut text_rng = Rng::for_stage(tc.seed, 2, "text_dropout");
    let mut curve = Vec::new();
    let mut acc = [0f64; 4];
    let mut acc_n = 0;
    for step in 0..tc.steps {
        if step == tc.steps * 4 / 5 {
            opt.set_learning_rate(tc.lr * 0.1);
        }
        let idx: Vec<usize> = (0..tc.batch).map(|_| rng.below(samples.len())).collect();
        let chosen: Vec<&TrainSample> = idx.iter().map(|&i| &samples[i]).collect();
        let inputs: Vec<&ObjectInput> = chosen.iter().map(|s| &s.input).collect();
        let mut encoder_batch = batch(&inputs);
        if tc.text_dropout > 0.0 {
            // One draw per object, in batch order; the batch's rows are the objects' semantic features.
            for row in encoder_batch.semantic.chunks_mut(cfg.semantic_dim()) {
                if text_rng.chance(tc.text_dropout) {
                    super::input::drop_text(row);
                }
            }
        }
        let z = net.encode(&encoder_batch, &dev)?;
        let (dt, ls) = net.box_heads(&z)?;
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
                super::refine::size_target(&s.input, &s.rotation_f, &s.size_m)
                    .component_div(&super::refine::size_reference(&s.input))
                    .map(|x| x.max(1e-3).ln() as f32)
                    .iter()
                    .copied()
                    .collect::<Vec<_>>()
            })
            .collect();
        let n = chosen.len();
        let l_t = mse(&dt, &Tensor::from_vec(dt_target, (n, 3), &dev)?)?;
        let l_s = mse(&ls, &Tensor::from_vec(ls_target, (n, 3), &dev)?)?;
        let l_r = match cfg.rotation {
            RotationHead::Flow => {
                let k = tc.draws.max(1);
                let mut rs = Vec::with_capacity(n * k);
                let mut ts = Vec::with_capacity(n * k);
                let mut vs = Vec::with_capacity(n * k * 3);
                for s in &chosen {
                    for _ in 0..k {
                        let t = rng.range(0.0, 1.0);
                        let r0 = so3::uniform(&mut rng);
                        let r1 = so3::symmetric_target(&s.symmetry, &r0, &s.rotation_f);
                        let (rt, v) = so3::path_point(cfg.path, &r0, &r1, t);
                        rs.push(rt);
                        ts.push(t as f32);
                        vs.extend([v.x as f32, v.y as f32, v.z as f32]);
                    }
                }
                let idx: Vec<u32> = (0..n as u32).flat_map(|i| std::iter::repeat_n(i, k)).collect();
                let zr = z.index_select(&Tensor::from_vec(idx, n * k, &dev)?, 0)?;
                let v_pred = net.velocity(&zr, &flatten(&rs, &dev)?, &Tensor::from_vec(ts, n * k, &dev)?)?;
                mse(&v_pred, &Tensor::from_vec(vs, (n * k, 3), &dev)?)?
            }
            RotationHead::Regression6d => {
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
        let loss = ((&l_r + &l_t)? + &l_s)?;
        opt.backward_step(&loss)?;
        let vals = [
            loss.to_scalar::<f32>()?,
            l_r.to_scalar::<f32>()?,
            l_t.to_scalar::<f32>()?,
            l_s.to_scalar::<f32>()?,
        ];
        for (a, v) in acc.iter_mut().zip(vals) {
            *a += f64::from(v);
        }
        acc_n += 1;
        if (step + 1).is_multiple_of(25) || step + 1 == tc.steps {
            let m = acc.map(|a| a / acc_n as f64);
            let p = CurvePoint {
                step: step + 1,
                loss: m[0],
                rotation_loss: m[1],
                translation_loss: m[2],
                size_loss: m[3],
            };
            on_log(&p);
            curve.push(p);
            acc = [0.0; 4];
            acc_n = 0;
        }
    }
    Ok(curve)
}

/// Mean symmetry-aware rotation error (degrees) of a predictor's estimates on samples.
pub fn rotation_error_deg(
    predictor: &super::predictor::FlowPredictor,
    samples: &[TrainSample],
    seed: u64,
) -> Result<f64> {
    let mut total = 0.0;
    for (i, chunk) in samples.chunks(32).enumerate() {
        let inputs: Vec<&ObjectInput> = chunk.iter().map(|s| &s.input).collect();
        let mut rngs: Vec<Rng> =
            (0..chunk.len()).map(|j| Rng::for_stage(seed, (i * 32 + j) as u64, "eval")).collect();
        let est = predictor.estimate_f(&inputs, &mut rngs, None)?;
        for (s, (r, _, _, _)) in chunk.iter().zip(est) {
            let t = so3::symmetric_target(&s.symmetry, &r, &s.rotation_f);
            total += so3::angle(&r, &t).to_degrees();
        }
    }
    Ok(total / samples.len().max(1) as f64)
}

/// Loss at the path kind (for tests).
pub fn path_name(p: PathKind) -> &'static str {
    match p {
        PathKind::Geodesic => "geodesic",
        PathKind::Paper => "paper",
    }
}

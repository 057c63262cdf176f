//! The network, in candle: a PointNet++ geometry stream (one or two local set-abstraction levels
//! over ball-query groups, then a global level), a semantic stream behind
//! [`SemanticEncoder`](super::input::SemanticEncoder) features (with an optional convolutional
//! encoder of the masked RGB crop), FiLM (or concat / geometry-only / semantic-only) fusion, translation and size heads, and
//! the SO(3) flow head (or a 6-D rotation regression head for the `regression6d` ablation).

use super::config::{FlowConfig, Fusion, RotationHead};
use candle_core::{D, DType, Device, Module, Result, Tensor};
use candle_nn::{Conv2d, Conv2dConfig, Linear, VarBuilder, conv2d, linear};

/// Width of the fused object code.
pub const Z_DIM: usize = 128;
/// Width of the Fourier embedding of t.
pub const T_DIM: usize = 8;

/// One batch of encoder inputs (row-major f32 buffers).
pub struct EncoderBatch {
    /// Objects in the batch.
    pub n: usize,
    /// Grouped neighbour offsets, `[n, M, K, 3]`.
    pub grouped: Vec<f32>,
    /// Group centres, `[n, M, 3]`.
    pub centres: Vec<f32>,
    /// Second level: indices into the batch's `[n * M]` first-level centres, `[n, M2, K2]`.
    pub index2: Vec<u32>,
    /// Second level: offsets, `[n, M2, K2, 3]`.
    pub offsets2: Vec<f32>,
    /// Second level: centres, `[n, M2, 3]`.
    pub centres2: Vec<f32>,
    /// Masked RGB crops in 0–1, `[n, P, P, 3]` (empty without the appearance stream).
    pub crops: Vec<f32>,
    /// Semantic features, `[n, S]`.
    pub semantic: Vec<f32>,
}

/// The model's layers.
pub struct FlowNet {
    cfg: FlowConfig,
    sa1: [Linear; 2],
    /// The global level without [`FlowConfig::sa2`]; the second local level with it.
    sa2: [Linear; 2],
    /// The global level after a second local one.
    sa3: Option<[Linear; 2]>,
    sem: Linear,
    /// The appearance stream: three stride-2 convolutions, then the fusion of its pooled code with
    /// the text and colour code.
    image: Option<([Conv2d; 3], Linear)>,
    film_gamma: Linear,
    film_beta: Linear,
    fuse: Linear,
    trans: [Linear; 2],
    size: [Linear; 2],
    flow: [Linear; 3],
    rot6d: [Linear; 2],
}

impl FlowNet {
    /// Builds (or loads, depending on the var builder) the layers.
    pub fn new(cfg: &FlowConfig, vb: VarBuilder) -> Result<Self> {
        let g = Self::geometry_dim(cfg);
        let fuse_in = match cfg.fusion {
            Fusion::Film | Fusion::GeometryOnly => g,
            Fusion::Concat => g + 64,
            Fusion::SemanticOnly => 64,
        };
        let sa3 = match cfg.sa2 {
            Some(_) => Some([linear(131, 256, vb.pp("sa3.0"))?, linear(256, g, vb.pp("sa3.1"))?]),
            None => None,
        };
        let image = match cfg.image_px {
            Some(_) => {
                let c = |i, o, name: &str| {
                    conv2d(i, o, 3, Conv2dConfig { padding: 1, stride: 2, ..Default::default() }, vb.pp(name))
                };
                Some((
                    [c(3, 16, "img.0")?, c(16, 32, "img.1")?, c(32, 64, "img.2")?],
                    linear(128, 64, vb.pp("img.fuse"))?,
                ))
            }
            None => None,
        };
        Ok(FlowNet {
            cfg: cfg.clone(),
            sa1: [linear(3, 32, vb.pp("sa1.0"))?, linear(32, 64, vb.pp("sa1.1"))?],
            sa2: [linear(67, 128, vb.pp("sa2.0"))?, linear(128, 128, vb.pp("sa2.1"))?],
            sa3,
            sem: linear(cfg.semantic_dim(), 64, vb.pp("sem"))?,
            image,
            film_gamma: linear(64, g, vb.pp("film.gamma"))?,
            film_beta: linear(64, g, vb.pp("film.beta"))?,
            fuse: linear(fuse_in, Z_DIM, vb.pp("fuse"))?,
            trans: [linear(Z_DIM, 64, vb.pp("trans.0"))?, linear(64, 3, vb.pp("trans.1"))?],
            size: [linear(Z_DIM, 64, vb.pp("size.0"))?, linear(64, 3, vb.pp("size.1"))?],
            flow: [
                linear(Z_DIM + 9 + T_DIM, 256, vb.pp("flow.0"))?,
                linear(256, 256, vb.pp("flow.1"))?,
                linear(256, 3, vb.pp("flow.2"))?,
            ],
            rot6d: [linear(Z_DIM, 128, vb.pp("rot6d.0"))?, linear(128, 6, vb.pp("rot6d.1"))?],
        })
    }

    /// Width of the geometry code: 128 after one local level, 256 after two.
    fn geometry_dim(cfg: &FlowConfig) -> usize {
        if cfg.sa2.is_some() { 256 } else { 128 }
    }

    /// The fused object code `z`, `[n, Z_DIM]`.
    pub fn encode(&self, b: &EncoderBatch, dev: &Device) -> Result<Tensor> {
        let (m, k) = (self.cfg.groups, self.cfg.group_size);
        let grouped = Tensor::from_slice(&b.grouped, (b.n * m * k, 3), dev)?;
        let h = self.sa1[1].forward(&self.sa1[0].forward(&grouped)?.relu()?)?.relu()?;
        let local = h.reshape((b.n, m, k, 64))?.max(2)?; // [n, M, 64]
        let centres = Tensor::from_slice(&b.centres, (b.n, m, 3), dev)?;
        let g = match (&self.sa3, self.cfg.sa2) {
            (Some(sa3), Some(l2)) => {
                let (m2, k2) = (l2.groups.min(m), l2.group_size);
                // Each second-level group: its neighbours' first-level codes with their offsets.
                let idx = Tensor::from_slice(&b.index2, b.n * m2 * k2, dev)?;
                let picked = local.reshape((b.n * m, 64))?.index_select(&idx, 0)?;
                let off = Tensor::from_slice(&b.offsets2, (b.n * m2 * k2, 3), dev)?;
                let h = Tensor::cat(&[&picked, &off], 1)?;
                let h = self.sa2[1].forward(&self.sa2[0].forward(&h)?.relu()?)?.relu()?;
                let picked = h.reshape((b.n, m2, k2, 128))?.max(2)?; // [n, M2, 128]
                let c2 = Tensor::from_slice(&b.centres2, (b.n, m2, 3), dev)?;
                let h = Tensor::cat(&[&picked, &c2], 2)?.reshape((b.n * m2, 131))?;
                let h = sa3[1].forward(&sa3[0].forward(&h)?.relu()?)?;
                h.reshape((b.n, m2, 256))?.max(1)? // [n, 256]
            }
            _ => {
                let h = Tensor::cat(&[&local, &centres], 2)?.reshape((b.n * m, 67))?;
                let h = self.sa2[1].forward(&self.sa2[0].forward(&h)?.relu()?)?;
                h.reshape((b.n, m, 128))?.max(1)? // [n, 128]
            }
        };
        let sem = Tensor::from_slice(&b.semantic, (b.n, self.cfg.semantic_dim()), dev)?;
        let mut s = self.sem.forward(&sem)?.relu()?; // [n, 64]
        if let (Some((convs, fuse)), Some(px)) = (&self.image, self.cfg.image_px) {
            let mut x = Tensor::from_slice(&b.crops, (b.n, px, px, 3), dev)?.permute((0, 3, 1, 2))?;
            for c in convs {
                x = c.forward(&x)?.relu()?;
            }
            let a = x.mean(3)?.mean(2)?; // [n, 64]
            s = fuse.forward(&Tensor::cat(&[&s, &a], 1)?)?.relu()?;
        }
        let fused = match self.cfg.fusion {
            Fusion::Film => {
                let gamma = self.film_gamma.forward(&s)?;
                let beta = self.film_beta.forward(&s)?;
                (g.mul(&(gamma + 1.0)?)? + beta)?
            }
            Fusion::Concat => Tensor::cat(&[&g, &s], 1)?,
            Fusion::GeometryOnly => g,
            Fusion::SemanticOnly => s,
        };
        self.fuse.forward(&fused)?.relu()
    }

    /// Translation offset (in units of the points' radius) and log size ratio, each `[n, 3]`.
    pub fn box_heads(&self, z: &Tensor) -> Result<(Tensor, Tensor)> {
        let t = self.trans[1].forward(&self.trans[0].forward(z)?.relu()?)?;
        let s = self.size[1].forward(&self.size[0].forward(z)?.relu()?)?;
        Ok((t, s))
    }

    /// The flow's body-frame velocity at rotations `r_flat` (`[n, 9]`, row-major) and times `t`
    /// (`[n]`), for object codes `z` (`[n, Z_DIM]`, one row per rotation).
    pub fn velocity(&self, z: &Tensor, r_flat: &Tensor, t: &Tensor) -> Result<Tensor> {
        let n = t.dims1()?;
        let freqs: Vec<f32> = (1..=T_DIM / 2).map(|k| 2.0 * std::f32::consts::PI * k as f32).collect();
        let f = Tensor::from_slice(&freqs, (1, T_DIM / 2), t.device())?;
        let arg = t.reshape((n, 1))?.broadcast_mul(&f)?;
        let emb = Tensor::cat(&[arg.sin()?, arg.cos()?], 1)?;
        let x = Tensor::cat(&[z, r_flat, &emb], 1)?;
        let h = self.flow[0].forward(&x)?.relu()?;
        let h = self.flow[1].forward(&h)?.relu()?;
        self.flow[2].forward(&h)
    }

    /// The `regression6d` head: the first two columns of the rotation, `[n, 6]` (unnormalised).
    pub fn rotation_6d(&self, z: &Tensor) -> Result<Tensor> {
        self.rot6d[1].forward(&self.rot6d[0].forward(z)?.relu()?)
    }

    /// Which rotation head this model trains and uses.
    pub fn rotation_head(&self) -> RotationHead {
        self.cfg.rotation
    }
}

/// Mean squared error.
pub fn mse(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    (a - b)?.sqr()?.mean_all()
}

/// Rows of a `[n, c]` f32 tensor.
pub fn rows(t: &Tensor) -> Result<Vec<Vec<f32>>> {
    t.to_dtype(DType::F32)?.to_vec2::<f32>()
}

/// Sum over the last dimension (used in tests).
pub fn row_sums(t: &Tensor) -> Result<Tensor> {
    t.sum(D::Minus1)
}

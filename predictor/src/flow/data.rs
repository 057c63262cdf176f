//! Training samples on disk: a generated data set is written once (`samples.safetensors` with the
//! numeric fields stacked per sample, `samples.json` with categories and symmetry labels) and read
//! back by every later training of the same `[data]` and input configuration, so that a training
//! resumed in another sitting, another seed or an ablation does not regenerate it.
//!
//! What is stored is what the grouping is computed from: a two-level model's inputs are regrouped
//! from the stored f32 points ([`super::input::group`], as they were grouped when generated); a
//! one-level (flow-v4 form) input keeps its stored groups.

use super::config::FlowConfig;
use super::input::{ObjectInput, PriorBox, group, points_of};
use super::train::TrainSample;
use candle_core::{DType, Device, Tensor};
use nalgebra::{Matrix3, Rotation3, Vector3};
use posebench_core::SymLabel;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// f64 fields per sample: centroid 3, radius 1, f_from_camera 9, prior centre 3, size 3, rotation 9
/// and whether it has one 1, in_fitted_frame 1, rotation_f 9, centre_f 3, size 3.
const F64_FIELDS: usize = 45;

#[derive(Serialize, Deserialize)]
struct Labels {
    categories: Vec<String>,
    /// Per sample: its category's index and symmetry label.
    samples: Vec<(usize, SymLabel)>,
}

fn rot9(r: &Rotation3<f64>) -> [f64; 9] {
    let m = r.matrix();
    [m[(0, 0)], m[(0, 1)], m[(0, 2)], m[(1, 0)], m[(1, 1)], m[(1, 2)], m[(2, 0)], m[(2, 1)], m[(2, 2)]]
}

fn rot_of(v: &[f64]) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::new(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8]))
}

fn err(path: &Path, e: impl std::fmt::Display) -> String {
    format!("{}: {e}", path.display())
}

/// Writes samples as `STEM.safetensors` and `STEM.json` in `dir`.
pub fn write_samples(dir: &Path, stem: &str, samples: &[TrainSample]) -> Result<(), String> {
    let n = samples.len();
    let tensors_path = dir.join(format!("{stem}.safetensors"));
    let first = samples.first().map(|s| &s.input);
    let width = |f: fn(&ObjectInput) -> usize| first.map_or(0, f);
    let mut tensors: HashMap<String, Tensor> = HashMap::new();
    let mut put_f32 = |name: &str, w: usize, f: &dyn Fn(&ObjectInput) -> &[f32]| -> Result<(), String> {
        let mut v = Vec::with_capacity(n * w);
        for s in samples {
            let x = f(&s.input);
            if x.len() != w {
                return Err(err(&tensors_path, format!("`{name}` widths differ between samples")));
            }
            v.extend_from_slice(x);
        }
        let t = Tensor::from_vec(v, (n, w), &Device::Cpu).map_err(|e| err(&tensors_path, e))?;
        tensors.insert(name.to_owned(), t);
        Ok(())
    };
    put_f32("points", width(|i| i.points.len()), &|i| &i.points)?;
    // Two-level inputs are regrouped from their points when read: their groups are not stored.
    let regrouped = first.is_some_and(|i| !i.level2.index.is_empty());
    let none: &[f32] = &[];
    put_f32("grouped", if regrouped { 0 } else { width(|i| i.grouped.len()) }, &|i| {
        if regrouped { none } else { &i.grouped }
    })?;
    put_f32("centres", if regrouped { 0 } else { width(|i| i.centres.len()) }, &|i| {
        if regrouped { none } else { &i.centres }
    })?;
    put_f32("semantic", width(|i| i.semantic.len()), &|i| &i.semantic)?;
    let crop_w = width(|i| i.crop.len());
    let crops: Vec<u8> = samples.iter().flat_map(|s| s.input.crop.iter().copied()).collect();
    if crops.len() != n * crop_w {
        return Err(err(&tensors_path, "`crop` widths differ between samples"));
    }
    tensors.insert(
        "crop".into(),
        Tensor::from_vec(crops, (n, crop_w), &Device::Cpu).map_err(|e| err(&tensors_path, e))?,
    );
    let mut f = Vec::with_capacity(n * F64_FIELDS);
    for s in samples {
        let i = &s.input;
        f.extend(i.centroid_f_m.iter());
        f.push(i.radius_m);
        f.extend(rot9(&i.f_from_camera));
        f.extend(i.prior.centre_f_m.iter());
        f.extend(i.prior.size_m.iter());
        f.extend(rot9(&i.prior.rotation_f.unwrap_or_else(Rotation3::identity)));
        f.push(if i.prior.rotation_f.is_some() { 1.0 } else { 0.0 });
        f.push(if i.in_fitted_frame { 1.0 } else { 0.0 });
        f.extend(rot9(&s.rotation_f));
        f.extend(s.centre_f_m.iter());
        f.extend(s.size_m.iter());
    }
    tensors.insert(
        "f64".into(),
        Tensor::from_vec(f, (n, F64_FIELDS), &Device::Cpu).map_err(|e| err(&tensors_path, e))?,
    );
    let mut categories: Vec<String> = samples.iter().map(|s| s.category.clone()).collect();
    categories.sort();
    categories.dedup();
    let labels = Labels {
        samples: samples
            .iter()
            .map(|s| (categories.binary_search(&s.category).unwrap_or(0), s.symmetry))
            .collect(),
        categories,
    };
    let tmp = dir.join(format!("{stem}.safetensors.tmp"));
    candle_core::safetensors::save(&tensors, &tmp).map_err(|e| err(&tmp, e))?;
    std::fs::rename(&tmp, &tensors_path).map_err(|e| err(&tensors_path, e))?;
    let json_path = dir.join(format!("{stem}.json"));
    let text = serde_json::to_vec(&labels).map_err(|e| err(&json_path, e))?;
    std::fs::write(&json_path, text).map_err(|e| err(&json_path, e))
}

/// Reads what [`write_samples`] wrote, regrouping two-level inputs for `cfg`.
pub fn read_samples(dir: &Path, stem: &str, cfg: &FlowConfig) -> Result<Vec<TrainSample>, String> {
    let tensors_path = dir.join(format!("{stem}.safetensors"));
    let json_path = dir.join(format!("{stem}.json"));
    let labels: Labels = std::fs::read(&json_path)
        .map_err(|e| err(&json_path, e))
        .and_then(|t| serde_json::from_slice(&t).map_err(|e| err(&json_path, e)))?;
    let t = candle_core::safetensors::load(&tensors_path, &Device::Cpu).map_err(|e| err(&tensors_path, e))?;
    let get = |name: &str| t.get(name).ok_or_else(|| err(&tensors_path, format!("no tensor `{name}`")));
    let f32s = |name: &str| -> Result<Vec<Vec<f32>>, String> {
        get(name)?.to_dtype(DType::F32).and_then(|x| x.to_vec2::<f32>()).map_err(|e| err(&tensors_path, e))
    };
    let (points, grouped, centres, semantic) =
        (f32s("points")?, f32s("grouped")?, f32s("centres")?, f32s("semantic")?);
    let crops = get("crop")?.to_vec2::<u8>().map_err(|e| err(&tensors_path, e))?;
    let f = get("f64")?.to_vec2::<f64>().map_err(|e| err(&tensors_path, e))?;
    let n = labels.samples.len();
    if [points.len(), grouped.len(), centres.len(), semantic.len(), crops.len(), f.len()]
        .iter()
        .any(|&k| k != n)
    {
        return Err(err(
            &tensors_path,
            format!("does not hold the {n} samples {} lists", json_path.display()),
        ));
    }
    let mut out = Vec::with_capacity(n);
    for (k, (cat, symmetry)) in labels.samples.into_iter().enumerate() {
        let v = &f[k];
        let v3 = |o: usize| Vector3::new(v[o], v[o + 1], v[o + 2]);
        let (grouped, centres, level2) = if cfg.sa2.is_some() {
            group(&points_of(&points[k]), cfg)
        } else {
            (grouped[k].clone(), centres[k].clone(), Default::default())
        };
        let input = ObjectInput {
            grouped,
            centres,
            level2,
            points: points[k].clone(),
            crop: crops[k].clone(),
            semantic: semantic[k].clone(),
            centroid_f_m: v3(0),
            radius_m: v[3],
            f_from_camera: rot_of(&v[4..13]),
            prior: PriorBox {
                centre_f_m: v3(13),
                size_m: v3(16),
                rotation_f: (v[28] > 0.5).then(|| rot_of(&v[19..28])),
            },
            in_fitted_frame: v[29] > 0.5,
        };
        out.push(TrainSample {
            input,
            rotation_f: rot_of(&v[30..39]),
            centre_f_m: v3(39),
            size_m: v3(42),
            symmetry,
            category: labels.categories.get(cat).cloned().unwrap_or_default(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::flow::config::SaLevel;
    use crate::flow::input::{input_from_points, semantic_features};
    use posebench_core::rng::Rng;

    fn sample(cfg: &FlowConfig, seed: u64) -> TrainSample {
        let mut rng = Rng::new(seed);
        let pts: Vec<Vector3<f64>> = (0..700)
            .map(|_| {
                Vector3::new(rng.range(-0.05, 0.05), rng.range(-0.03, 0.03), 0.9 + rng.range(-0.02, 0.02))
            })
            .collect();
        let mut input = input_from_points(
            &pts,
            Rotation3::from_axis_angle(&Vector3::x_axis(), 0.4),
            semantic_features("tea box", [0.1, 0.2, 0.3, 0.01, 0.02, 0.03]),
            cfg,
            7,
        )
        .unwrap();
        input.crop = (0..cfg.image_px.map_or(0, |p| p * p * 3)).map(|i| (i * 7 % 251) as u8).collect();
        input.prior.rotation_f =
            seed.is_multiple_of(2).then(|| Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3));
        TrainSample {
            input,
            rotation_f: Rotation3::from_axis_angle(&Vector3::y_axis(), 1.1),
            centre_f_m: Vector3::new(0.01, -0.02, 0.93),
            size_m: Vector3::new(0.1, 0.06, 0.04),
            symmetry: SymLabel::NONE,
            category: ["tea_box", "book"][seed as usize % 2].into(),
        }
    }

    #[test]
    fn samples_read_back_as_written_and_two_level_inputs_regroup_identically() {
        let two = FlowConfig {
            points: 128,
            groups: 32,
            group_size: 8,
            sa2: Some(SaLevel { groups: 8, group_size: 8, ball_radius: 0.6 }),
            image_px: Some(8),
            ..FlowConfig::plain()
        };
        let one = FlowConfig { points: 128, groups: 32, group_size: 8, ..FlowConfig::plain() };
        let dir = std::env::temp_dir().join(format!("posebench-data-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for cfg in [two, one] {
            let written: Vec<TrainSample> = (0..3).map(|i| sample(&cfg, i)).collect();
            write_samples(&dir, "s", &written).unwrap();
            let read = read_samples(&dir, "s", &cfg).unwrap();
            assert_eq!(read.len(), 3);
            for (a, b) in written.iter().zip(&read) {
                assert_eq!(a.input, b.input, "the input, groups included");
                assert_eq!((a.rotation_f, a.centre_f_m, a.size_m), (b.rotation_f, b.centre_f_m, b.size_m));
                assert_eq!((&a.category, a.symmetry), (&b.category, b.symmetry));
            }
        }
        std::fs::write(dir.join("s.json"), "{\"categories\": [], \"samples\": []}").unwrap();
        let e = read_samples(&dir, "s", &FlowConfig::plain()).map(|_| ()).unwrap_err();
        assert!(e.contains("s.safetensors") && e.contains("does not hold"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

//! `posebench train CONFIG.toml --out DIR`: generates training data with the project's own scene
//! generator and renderer — **train-split categories only**, with the depth-sensor and segmenter
//! models of the config — and trains the `flow` model on it (`posebench_predictor::flow::train`).
//! Writes `flow.safetensors`, `flow.json` (model and training configuration, data summary, the
//! training and validation curves, speed, validation and chance rotation errors) and `curve.md`.
//! The generated samples are cached ([`dataset`]); a training checkpoints and resumes
//! (`harness/src/cli/train.rs`).
//!
//! ```toml
//! name = "flow-v1"
//! [data]
//! seed = 7                 # scene seed
//! scenes_per_domain = 8
//! objects = 20
//! depth_model = "kinect"   # perfect | kinect | stereo | learned-stereo
//! segmenter = "degraded"   # perfect | degraded
//! validation_scenes = 3    # the last scenes, held out for the validation error
//! holdout_categories = []  # train-split categories left out (category-level validation)
//! asset_manifests = []     # manifests (relative to the config file) whose train-split real meshes
//!                          # join the data; their zero-shot entries never do
//! [model]                  # posebench_predictor::flow::FlowConfig (frame, refine, box, ... optional)
//! [train]                  # posebench_predictor::flow::train::TrainConfig, with
//!                          # data_fraction and leave_out_categories narrowing the cached data
//!                          # set ([`select`]) without regenerating it
//! ```

use crate::run::render::{SceneAssets, render_scene};
use nalgebra::Vector3;
use posebench_core::{Domain, Split};
use posebench_predictor::flow::train::{TrainConfig, TrainSample, perturbed};
use posebench_predictor::flow::{FlowConfig, Stage, object_input};
use posebench_render::segmenter::{DegradedParams, SegmenterModel};
use posebench_render::sensor::DepthModel;
use posebench_render::{RenderParams, Renderer};
use posebench_scenes::{Catalog, SceneSpec, SettleParams, generate_scene};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The `[data]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataConfig {
    /// Scene seed.
    pub seed: u64,
    /// Scenes per domain.
    pub scenes_per_domain: usize,
    /// Objects per scene (at most).
    pub objects: usize,
    /// `perfect`, `kinect`, `stereo` or `learned-stereo`.
    pub depth_model: String,
    /// `perfect` or `degraded`.
    pub segmenter: String,
    /// Scenes per domain held out for validation (the last ones).
    pub validation_scenes: usize,
    /// Train-split categories left out of the data altogether (category-level validation: choose
    /// inference settings for unseen categories on a suite of these, never on the zero-shot suite).
    #[serde(default)]
    pub holdout_categories: Vec<String>,
    /// Asset manifests, relative to the config file: their train-split meshes join the train
    /// categories (an asset category of a procedural name joins it).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub asset_manifests: Vec<std::path::PathBuf>,
}

/// A training config file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainFile {
    /// Name.
    pub name: String,
    /// Data generation.
    pub data: DataConfig,
    /// The model.
    pub model: FlowConfig,
    /// Optimisation.
    pub train: TrainConfig,
}

/// Samples and where they came from.
pub struct Dataset {
    /// Training samples.
    pub train: Vec<TrainSample>,
    /// Validation samples (held-out scenes).
    pub validation: Vec<TrainSample>,
    /// The categories drawn from.
    pub categories: Vec<String>,
    /// Scenes generated.
    pub scenes: usize,
}

/// Parses the sensor names of `[data]`.
pub fn models(data: &DataConfig) -> Result<(DepthModel, SegmenterModel), String> {
    let depth = match data.depth_model.as_str() {
        "perfect" => DepthModel::Perfect,
        "kinect" => DepthModel::Kinect(Default::default()),
        "stereo" => DepthModel::Stereo(Default::default()),
        "learned-stereo" => DepthModel::LearnedStereo(Default::default()),
        other => {
            return Err(format!(
                "[data] depth_model = {other:?}: expected perfect, kinect, stereo or learned-stereo"
            ));
        }
    };
    let seg = match data.segmenter.as_str() {
        "perfect" => SegmenterModel::Perfect,
        "degraded" => SegmenterModel::Degraded(DegradedParams::default()),
        other => return Err(format!("[data] segmenter = {other:?}: expected perfect or degraded")),
    };
    Ok((depth, seg))
}

/// Generates scenes from the train split, renders every view and turns each segmented object into a
/// sample (network input + ground truth in the frame F).
pub fn generate(
    file: &TrainFile,
    config_dir: &std::path::Path,
    renderer: &mut Renderer,
) -> anyhow::Result<Dataset> {
    let mut catalog = Catalog::builtin();
    for m in &file.data.asset_manifests {
        let path = config_dir.join(m);
        let (models, warnings) = posebench_scenes::assets::load_manifest(&path)
            .map_err(|e| anyhow::anyhow!("[data] asset_manifests: {e}"))?;
        // Only the train split may be trained on.
        let train: Vec<_> = models.into_iter().filter(|m| m.split == Split::Train).collect();
        for w in warnings.into_iter().chain(catalog.add_assets(train)) {
            tracing::warn!("{w}");
        }
    }
    let mut categories = catalog.categories_of(Split::Train);
    for h in &file.data.holdout_categories {
        anyhow::ensure!(
            categories.contains(h),
            "[data] holdout_categories: {h:?} is not a train-split category (one of {})",
            categories.join(", ")
        );
    }
    categories.retain(|c| !file.data.holdout_categories.contains(c));
    let (depth, seg) = models(&file.data).map_err(anyhow::Error::msg)?;
    let mut specs = Vec::new();
    for (d, domain) in Domain::ALL.into_iter().enumerate() {
        for i in 0..file.data.scenes_per_domain {
            specs.push((
                i >= file.data.scenes_per_domain.saturating_sub(file.data.validation_scenes),
                SceneSpec {
                    scene_id: format!("train-{domain}-{i:03}"),
                    domain,
                    seed: file.data.seed,
                    index: (d * 1000 + i) as u64,
                    max_objects: file.data.objects,
                    categories: categories.clone(),
                    owed: Vec::new(),
                    fridge: false,
                },
            ));
        }
    }
    // Scenes settle on every core, whatever thread count the training's kernels are given
    // (`RAYON_NUM_THREADS`, which rayon's global pool also reads).
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(cores).build()?;
    let scenes: Vec<(bool, anyhow::Result<posebench_core::Scene>)> = pool.install(|| {
        specs
            .par_iter()
            .map(|(val, s)| {
                (*val, generate_scene(s, &catalog, &SettleParams::default()).map_err(anyhow::Error::from))
            })
            .collect()
    });
    let mut out = Dataset { train: Vec::new(), validation: Vec::new(), categories, scenes: scenes.len() };
    for (k, (val, scene)) in scenes.into_iter().enumerate() {
        let scene = scene?;
        let assets = SceneAssets::resolve(&scene, &catalog).map_err(anyhow::Error::msg)?;
        let views = render_scene(renderer, &scene, &assets, &RenderParams::default(), &depth)?;
        for (vi, v) in views.iter().enumerate() {
            let obs = crate::run::observe::observe(
                &scene,
                v,
                &seg,
                file.data.seed ^ ((k as u64) << 20) ^ vi as u64,
            );
            let camera_from_world = v.camera.world_from_camera.inverse();
            for q in &obs.objects {
                let Some(o) = scene.objects.iter().find(|o| o.instance_id == q.instance_id) else { continue };
                if v.view.visib_fract.get(&o.instance_id).copied().unwrap_or(0.0) < 0.1 {
                    continue;
                }
                let Ok(input) = object_input(&obs, q, &file.model) else { continue };
                let c = camera_from_world.compose(&o.world_from_object);
                let sample = TrainSample {
                    rotation_f: input.f_from_camera * c.rotation,
                    centre_f_m: input.f_from_camera * c.translation_m,
                    size_m: Vector3::new(o.size_m.x, o.size_m.y, o.size_m.z),
                    symmetry: o.symmetry,
                    category: o.category.clone(),
                    input,
                };
                if val { out.validation.push(sample) } else { out.train.push(sample) }
            }
        }
    }
    Ok(out)
}

/// Narrows `data` to what the training of `tc` uses: the objects of `[train] leave_out_categories`
/// leave the training and validation objects and the category list (so the model counts them as
/// unseen), then a seeded `[train] data_fraction` of the training objects stays, in its order. The
/// draw is a prefix of one seeded permutation, so the ×¼ objects of a seed are among its ×½. For a
/// refiner (`stage = "refine"`), each validation object is then seen from a simulated estimate
/// ([`perturbed`], `[train] perturb_deg`), drawn from a fixed stream, the same for every refiner of
/// that setting.
pub fn select(data: &mut Dataset, tc: &TrainConfig, model: &FlowConfig) -> Result<(), String> {
    for c in &tc.leave_out_categories {
        if !data.categories.contains(c) {
            return Err(format!(
                "[train] leave_out_categories: {c:?} is not a category of the data set (one of {})",
                data.categories.join(", ")
            ));
        }
    }
    check_train(tc, model)?;
    let left_out = |category: &String| tc.leave_out_categories.contains(category);
    data.train.retain(|s| !left_out(&s.category));
    data.validation.retain(|s| !left_out(&s.category));
    data.categories.retain(|c| !left_out(c));
    let mut kept = kept_objects(data.train.len(), tc.data_fraction, tc.seed).into_iter();
    data.train.retain(|_| kept.next().unwrap_or(false));
    if model.stage == Stage::Refine {
        let mut rng = posebench_core::rng::Rng::for_stage(0, 4, "refine_validation");
        data.validation = data.validation.iter().map(|s| perturbed(s, &mut rng, tc.perturb_deg)).collect();
    }
    Ok(())
}

/// Refuses a `[train] data_fraction` outside (0, 1], a `rotation_weight` that is not a finite
/// positive number, and a `perturb_deg` outside (0, 180] for a refiner or other than 0 for an
/// estimating model (before any data is generated or read).
pub fn check_train(tc: &TrainConfig, model: &FlowConfig) -> Result<(), String> {
    if !(tc.data_fraction > 0.0 && tc.data_fraction <= 1.0) {
        return Err(format!("[train] data_fraction = {}: expected a share in (0, 1]", tc.data_fraction));
    }
    if !(tc.rotation_weight.is_finite() && tc.rotation_weight > 0.0) {
        return Err(format!(
            "[train] rotation_weight = {}: expected a finite weight above 0",
            tc.rotation_weight
        ));
    }
    match model.stage {
        Stage::Refine if !(tc.perturb_deg > 0.0 && tc.perturb_deg <= 180.0) => Err(format!(
            "[train] perturb_deg = {}: a refiner (`[model] stage = \"refine\"`) needs the largest simulated estimate error, in (0, 180] degrees",
            tc.perturb_deg
        )),
        Stage::Estimate if tc.perturb_deg != 0.0 => Err(format!(
            "[train] perturb_deg = {}: only a refiner (`[model] stage = \"refine\"`) is trained on simulated estimates",
            tc.perturb_deg
        )),
        _ => Ok(()),
    }
}

/// Which of `n` objects a `fraction` keeps: `round(n · fraction)` of them (at least one), the first
/// of a permutation drawn from `seed`.
fn kept_objects(n: usize, fraction: f64, seed: u64) -> Vec<bool> {
    if fraction >= 1.0 || n == 0 {
        return vec![true; n];
    }
    let keep = ((n as f64 * fraction).round() as usize).clamp(1, n);
    let mut order: Vec<usize> = (0..n).collect();
    let mut rng = posebench_core::rng::Rng::for_stage(seed, 3, "data_fraction");
    for i in 0..keep {
        let j = i + rng.below(n - i);
        order.swap(i, j);
    }
    let mut kept = vec![false; n];
    for &i in &order[..keep] {
        kept[i] = true;
    }
    kept
}

/// What a cached data set was generated for: the `[data]` table and every model field that shapes
/// the network input (a cache of another key is refused, never silently reused).
pub fn data_key(file: &TrainFile) -> serde_json::Value {
    let m = &file.model;
    serde_json::json!({
        "format": 1,
        "data": file.data,
        "input": {
            "points": m.points, "groups": m.groups, "group_size": m.group_size,
            "ball_radius": m.ball_radius, "sa2": m.sa2, "image_px": m.image_px,
            "frame": m.frame, "prior": m.prior, "fit": m.fit,
        },
    })
}

/// The data set of `file`: read from `cache` when it holds this [`data_key`], else generated and
/// written there (`key.json`, `train.*`, `validation.*`).
pub fn dataset(
    file: &TrainFile,
    config_dir: &std::path::Path,
    cache: &std::path::Path,
    renderer: &mut Renderer,
) -> anyhow::Result<(Dataset, bool)> {
    use posebench_predictor::flow::data::{read_samples, write_samples};
    let key = data_key(file);
    let key_path = cache.join("key.json");
    if key_path.exists() {
        let saved: serde_json::Value = serde_json::from_slice(&std::fs::read(&key_path)?)
            .map_err(|e| anyhow::anyhow!("{}: {e}", key_path.display()))?;
        anyhow::ensure!(
            saved["key"] == key,
            "{}: this data cache was generated for another [data] or input configuration; give another --data folder or remove it",
            key_path.display()
        );
        let train = read_samples(cache, "train", &file.model).map_err(anyhow::Error::msg)?;
        let validation = read_samples(cache, "validation", &file.model).map_err(anyhow::Error::msg)?;
        let categories = serde_json::from_value(saved["categories"].clone())?;
        let scenes = saved["scenes"].as_u64().unwrap_or(0) as usize;
        return Ok((Dataset { train, validation, categories, scenes }, true));
    }
    let data = generate(file, config_dir, renderer)?;
    std::fs::create_dir_all(cache).map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", cache.display()))?;
    write_samples(cache, "train", &data.train).map_err(anyhow::Error::msg)?;
    write_samples(cache, "validation", &data.validation).map_err(anyhow::Error::msg)?;
    let saved = serde_json::json!({ "key": key, "categories": data.categories, "scenes": data.scenes });
    crate::fsutil::write_atomic(&key_path, &serde_json::to_vec_pretty(&saved)?)?;
    Ok((data, false))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn empty(categories: &[&str]) -> Dataset {
        Dataset {
            train: Vec::new(),
            validation: Vec::new(),
            categories: categories.iter().map(|c| c.to_string()).collect(),
            scenes: 0,
        }
    }

    fn tc(fraction: f64, leave_out: &[&str]) -> TrainConfig {
        TrainConfig {
            steps: 1,
            batch: 1,
            draws: 1,
            lr: 1e-3,
            seed: 7,
            text_dropout: 0.0,
            data_fraction: fraction,
            leave_out_categories: leave_out.iter().map(|c| c.to_string()).collect(),
            perturb_deg: 0.0,
            rotation_weight: 1.0,
        }
    }

    #[test]
    fn left_out_categories_leave_the_category_list() {
        let mut d = empty(&["mug", "bowl", "shoe"]);
        select(&mut d, &tc(1.0, &["bowl"]), &FlowConfig::plain()).unwrap();
        assert_eq!(d.categories, ["mug", "shoe"]);
    }

    #[test]
    fn bad_selections_name_the_field_and_value() {
        let plain = FlowConfig::plain();
        let e = select(&mut empty(&["mug"]), &tc(1.0, &["teapot"]), &plain).unwrap_err();
        assert!(e.contains("leave_out_categories") && e.contains("\"teapot\"") && e.contains("mug"), "{e}");
        for f in [0.0, -0.5, 1.5, f64::NAN] {
            let e = select(&mut empty(&["mug"]), &tc(f, &[]), &plain).unwrap_err();
            assert!(e.contains("data_fraction") && e.contains(&f.to_string()), "{e}");
        }
        let refiner = FlowConfig { stage: Stage::Refine, ..FlowConfig::plain() };
        for d in [0.0, -3.0, 200.0, f64::NAN] {
            let e = check_train(&TrainConfig { perturb_deg: d, ..tc(1.0, &[]) }, &refiner).unwrap_err();
            assert!(e.contains("perturb_deg") && e.contains(&d.to_string()) && e.contains("refiner"), "{e}");
        }
        let e = check_train(&TrainConfig { perturb_deg: 30.0, ..tc(1.0, &[]) }, &plain).unwrap_err();
        assert!(e.contains("perturb_deg = 30") && e.contains("only a refiner"), "{e}");
        assert_eq!(check_train(&TrainConfig { perturb_deg: 30.0, ..tc(1.0, &[]) }, &refiner), Ok(()));
        for w in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = check_train(&TrainConfig { rotation_weight: w, ..tc(1.0, &[]) }, &plain).unwrap_err();
            assert!(e.contains(&format!("rotation_weight = {w}")), "{e}");
        }
        assert_eq!(check_train(&TrainConfig { rotation_weight: 20.0, ..tc(1.0, &[]) }, &plain), Ok(()));
    }

    #[test]
    fn a_fraction_keeps_its_share_nested_and_seeded() {
        let count = |k: &[bool]| k.iter().filter(|&&b| b).count();
        let quarter = kept_objects(1000, 0.25, 7);
        let half = kept_objects(1000, 0.5, 7);
        assert_eq!((count(&quarter), count(&half)), (250, 500));
        assert!(quarter.iter().zip(&half).all(|(q, h)| !q || *h), "the ×¼ objects are among the ×½");
        assert_eq!(quarter, kept_objects(1000, 0.25, 7));
        assert_ne!(quarter, kept_objects(1000, 0.25, 8));
        // Spread over the whole data set (its scenes come in domain order), not a block of it.
        assert!((100..150).contains(&count(&quarter[..500])), "{}", count(&quarter[..500]));
        assert_eq!(count(&kept_objects(3, 0.01, 7)), 1);
        assert_eq!(kept_objects(5, 1.0, 7), vec![true; 5]);
    }
}

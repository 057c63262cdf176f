//! Suites: benchmark definitions in TOML, read in two stages (ripgrep's LowArgs → HiArgs): a serde
//! [`SuiteConfig`] that is only validated, then a resolved [`SuitePlan`] that owns live objects (the
//! catalog with any asset manifests loaded, one [`SceneSpec`] per scene). Only the resolver touches
//! files besides the suite itself.
//!
//! ```toml
//! name = "smoke"
//! seed = 20261212
//! split = "zero_shot"                 # zero_shot | train | all: which categories scenes draw from
//! categories = []                     # optional explicit list: instead of the split's whole pool;
//!                                     # with `split` too, every listed category must be of it
//! asset_manifests = ["../../shared/assets/manifest.json"]   # relative to the suite file
//!
//! [[scenes]]
//! domain = "supermarket"              # supermarket | household | logistics
//! count = 1
//! objects = 12
//!
//! [perception]                        # optional; the default is the paper's setting:
//! depth_model = "learned-stereo"      # perfect | kinect | stereo | learned-stereo (what the predictor sees)
//! segmenter = "degraded"              # perfect | degraded (the masks it is given)
//! resolution = "640x480"              # 640x480 | 1280x720 (RGB stream; D435 colour intrinsics)
//!                                     # (`posebench run --depth-model/--segmenter` override them)
//!
//! [grasp]                             # optional: grasp trials in every run of this suite
//! enabled = true                      # (`posebench run --grasp` enables them for one run)
//! clutter = true                      # also clutter rounds (`--grasp-clutter`)
//! gripper = "auto"                    # franka | wide | suction | bellows | pad | auto (`--gripper`)
//!
//! [balance]                           # optional: category-balanced draws
//! per_category = 40                   # placements each category of the pool is owed, spread over
//!                                     # the scenes of its domain first (`posebench_scenes::balance`)
//! ```
//!
//! Unknown keys are errors, as are unknown values; each message names the file, the key and what
//! is allowed.

use posebench_core::{Domain, Split};
use posebench_render::camera::Resolution;
use posebench_render::segmenter::{DegradedParams, SegmenterModel};
use posebench_render::sensor::DepthModel;
use posebench_scenes::assets::load_manifest;
use posebench_scenes::{Catalog, SceneSpec};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Which categories a suite draws from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SplitChoice {
    /// Held-out categories only (the benchmark setting).
    ZeroShot,
    /// Training categories only.
    Train,
    /// Everything.
    All,
}

impl SplitChoice {
    /// The choice of exactly the categories of `split`.
    pub fn of(split: Split) -> Self {
        match split {
            Split::ZeroShot => SplitChoice::ZeroShot,
            Split::Train => SplitChoice::Train,
        }
    }

    /// Whether a category of `split` belongs to this choice.
    pub fn admits(self, split: Split) -> bool {
        self == SplitChoice::All || self == SplitChoice::of(split)
    }

    /// The name a suite file spells it with.
    pub fn name(self) -> &'static str {
        match self {
            SplitChoice::ZeroShot => "zero_shot",
            SplitChoice::Train => "train",
            SplitChoice::All => "all",
        }
    }
}

/// One group of scenes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenesConfig {
    /// Layout kind.
    pub domain: Domain,
    /// How many scenes of this kind.
    pub count: usize,
    /// Objects per scene (at most; layouts may place fewer when space runs out).
    pub objects: usize,
    /// Supermarket scenes only: a reach-in cooler with stocked shelves and its door opened 60–80°
    /// (a `fridge_door`, an evaluated part on a revolute joint: the close-door task). Default
    /// false.
    #[serde(default)]
    pub fridge: bool,
}

/// A suite file as written (validated, not resolved). No `Default`: the author chooses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteConfig {
    /// Suite name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The suite seed.
    pub seed: u64,
    /// Category split: the pool scenes draw from, or with `categories` the split every listed one must
    /// be of. Required unless `categories` lists the pool.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<SplitChoice>,
    /// Explicit category list (the pool instead of the split's when not empty).
    #[serde(default)]
    pub categories: Vec<String>,
    /// Asset manifests, relative to the suite file.
    #[serde(default)]
    pub asset_manifests: Vec<PathBuf>,
    /// Scene groups.
    pub scenes: Vec<ScenesConfig>,
    /// The sensors the predictor sees (default: learned-stereo depth, degraded segmenter).
    #[serde(default)]
    pub perception: PerceptionConfig,
    /// Grasp trials.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp: Option<GraspConfig>,
    /// Category-balanced draws (absent: the layouts' own draws).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub balance: Option<BalanceConfig>,
    /// A sequence of frames per scene from a moving main camera (absent: every camera, one frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sequence: Option<crate::plan::sequence::SequenceConfig>,
}

/// The suite's `[balance]` table: every category of the pool is owed to the scenes this many
/// times before any is generated (`posebench_scenes::balance`), so that small samples do not decide
/// a category's numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BalanceConfig {
    /// Placements owed per category (what is evaluated is fewer: the segmenter misses some, some
    /// are out of every view, and what fits nowhere stays short).
    pub per_category: usize,
}

/// Which depth-sensor model the predictor sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum DepthChoice {
    /// Rendered z-depth.
    Perfect,
    /// Kinect-style noise and dropout.
    Kinect,
    /// Active stereo (a RealSense D435: IR dot pattern, census block matching).
    Stereo,
    /// A learned stereo network's error structure (the paper's setting: FoundationStereo).
    #[serde(rename = "learned-stereo")]
    LearnedStereo,
}

impl DepthChoice {
    /// The sensor model, with its default parameters.
    pub fn model(self) -> DepthModel {
        match self {
            DepthChoice::Perfect => DepthModel::Perfect,
            DepthChoice::Kinect => DepthModel::Kinect(Default::default()),
            DepthChoice::Stereo => DepthModel::Stereo(Default::default()),
            DepthChoice::LearnedStereo => DepthModel::LearnedStereo(Default::default()),
        }
    }

    /// The name a suite file spells it with.
    pub fn name(self) -> &'static str {
        match self {
            DepthChoice::Perfect => "perfect",
            DepthChoice::Kinect => "kinect",
            DepthChoice::Stereo => "stereo",
            DepthChoice::LearnedStereo => "learned-stereo",
        }
    }
}

/// Which segmenter model gives the predictor its masks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum SegmenterChoice {
    /// Rendered visible masks.
    Perfect,
    /// Eroded, small objects missed, touching objects merged (an open-vocabulary segmenter).
    Degraded,
}

impl SegmenterChoice {
    /// The segmenter model, with its default parameters.
    pub fn model(self) -> SegmenterModel {
        match self {
            SegmenterChoice::Perfect => SegmenterModel::Perfect,
            SegmenterChoice::Degraded => SegmenterModel::Degraded(DegradedParams::default()),
        }
    }

    /// The name a suite file spells it with.
    pub fn name(self) -> &'static str {
        match self {
            SegmenterChoice::Perfect => "perfect",
            SegmenterChoice::Degraded => "degraded",
        }
    }
}

/// The suite's `[perception]` table: the sensors between the scene and the predictor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionConfig {
    /// Depth-sensor model.
    #[serde(default = "default_depth")]
    pub depth_model: DepthChoice,
    /// Segmenter model.
    #[serde(default = "default_segmenter")]
    pub segmenter: SegmenterChoice,
    /// The RGB stream's resolution (`640x480`, the default, or `1280x720`): the cameras'
    /// intrinsics, a RealSense D435's colour stream.
    #[serde(default, skip_serializing_if = "is_default_resolution")]
    pub resolution: Resolution,
}

/// Parses a `--resolution` argument.
pub fn parse_resolution(text: &str) -> Result<Resolution, String> {
    Resolution::parse(text).ok_or_else(|| format!("{text:?}: allowed values are 640x480 and 1280x720"))
}

fn is_default_resolution(r: &Resolution) -> bool {
    *r == Resolution::default()
}

fn default_depth() -> DepthChoice {
    DepthChoice::LearnedStereo
}

fn default_segmenter() -> SegmenterChoice {
    SegmenterChoice::Degraded
}

impl Default for PerceptionConfig {
    /// The paper's setting: learned stereo depth and a degraded (open-vocabulary) segmenter.
    fn default() -> Self {
        PerceptionConfig {
            depth_model: default_depth(),
            segmenter: default_segmenter(),
            resolution: Resolution::default(),
        }
    }
}

impl PerceptionConfig {
    /// One line for reports: `learned-stereo depth, degraded segmenter` (and `, 1280x720 RGB` when
    /// not the default resolution).
    pub fn describe(&self) -> String {
        let res = if self.resolution == Resolution::default() {
            String::new()
        } else {
            format!(", {} RGB", self.resolution.name())
        };
        format!("{} depth, {} segmenter{res}", self.depth_model.name(), self.segmenter.name())
    }
}

/// The suite's `[grasp]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspConfig {
    /// Run grasp trials.
    pub enabled: bool,
    /// Also run clutter rounds (VGN-style clearing, with percent cleared).
    #[serde(default)]
    pub clutter: bool,
    /// The gripper (`--gripper` overrides it); default franka.
    #[serde(default)]
    pub gripper: Option<posebench_core::GripperChoice>,
}

/// A bad suite.
#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    /// Cannot read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// Not valid TOML for a suite (unknown key, bad value, missing key).
    #[error("{path}: {message}")]
    Parse {
        /// File.
        path: PathBuf,
        /// The parser's message (key, line and allowed values).
        message: String,
    },
    /// A semantic problem.
    #[error("{path}: key `{key}`: {problem}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// Key.
        key: String,
        /// What is wrong.
        problem: String,
    },
    /// An asset manifest failed to load.
    #[error("{path}: key `asset_manifests`: {source}")]
    Assets {
        /// Suite file.
        path: PathBuf,
        /// The asset error (names the asset file).
        source: posebench_scenes::assets::AssetError,
    },
}

/// A resolved suite: the catalog and the scenes to generate.
pub struct SuitePlan {
    /// The config as read.
    pub config: SuiteConfig,
    /// The suite file.
    pub path: PathBuf,
    /// The catalog (procedural + assets).
    pub catalog: Catalog,
    /// One spec per scene, in order.
    pub scenes: Vec<SceneSpec>,
    /// Warnings from asset loading.
    pub warnings: Vec<String>,
}

/// Reads and validates a suite file (stage one).
pub fn read_suite(path: &Path) -> Result<SuiteConfig, SuiteError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| SuiteError::Io { path: path.to_owned(), source })?;
    let config: SuiteConfig = toml::from_str(&text).map_err(|e| SuiteError::Parse {
        path: path.to_owned(),
        message: e.to_string().trim_end().to_owned(),
    })?;
    let invalid = |key: &str, problem: String| SuiteError::Invalid {
        path: path.to_owned(),
        key: key.to_owned(),
        problem,
    };
    if config.scenes.is_empty() {
        return Err(invalid("scenes", "at least one [[scenes]] group is required".into()));
    }
    if config.split.is_none() && config.categories.is_empty() {
        return Err(invalid(
            "split",
            "missing: zero_shot, train or all (or list the pool in `categories`)".into(),
        ));
    }
    for (i, s) in config.scenes.iter().enumerate() {
        if s.count == 0 || s.count > 1000 {
            return Err(invalid(
                &format!("scenes[{i}].count"),
                format!("{} is out of range 1..=1000", s.count),
            ));
        }
        if s.objects == 0 || s.objects > 200 {
            return Err(invalid(
                &format!("scenes[{i}].objects"),
                format!("{} is out of range 1..=200", s.objects),
            ));
        }
        if s.fridge && s.domain != Domain::Supermarket {
            return Err(invalid(
                &format!("scenes[{i}].fridge"),
                format!("true for a {} group: only supermarket scenes have a cooler", s.domain),
            ));
        }
    }
    if let Some(b) = config.balance
        && (b.per_category == 0 || b.per_category > 10_000)
    {
        return Err(invalid("balance.per_category", format!("{} is out of range 1..=10000", b.per_category)));
    }
    if let Some(Err((key, problem))) = config.sequence.as_ref().map(|s| s.validate()) {
        return Err(invalid(&key, problem));
    }
    Ok(config)
}

/// Resolves a suite (stage two): loads manifests, builds the catalog and the scene specs.
pub fn resolve_suite(path: &Path) -> Result<SuitePlan, SuiteError> {
    let config = read_suite(path)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut catalog = Catalog::builtin();
    let mut warnings = Vec::new();
    for m in &config.asset_manifests {
        let (models, w) = load_manifest(&dir.join(m))
            .map_err(|source| SuiteError::Assets { path: path.to_owned(), source })?;
        warnings.extend(w);
        warnings.extend(catalog.add_assets(models));
    }
    let names = catalog.category_names();
    let pool: Vec<String> = if config.categories.is_empty() {
        names
            .iter()
            .filter(|(_, _, split)| config.split.is_none_or(|choice| choice.admits(*split)))
            .map(|(n, _, _)| n.clone())
            .collect()
    } else {
        for (i, c) in config.categories.iter().enumerate() {
            let invalid = |problem| SuiteError::Invalid {
                path: path.to_owned(),
                key: format!("categories[{i}]"),
                problem,
            };
            let Some((_, _, split)) = names.iter().find(|(n, _, _)| n == c) else {
                let known: Vec<&str> = names.iter().map(|(n, _, _)| n.as_str()).collect();
                return Err(invalid(format!("unknown category {c:?}; known: {}", known.join(", "))));
            };
            if let Some(choice) = config.split.filter(|choice| !choice.admits(*split)) {
                // A zero-shot suite that lists a train category would claim what it does not test.
                return Err(invalid(format!(
                    "{c:?} is a {} category, and the suite's split is {}: list it with split = \"all\" \
                     or without `split`",
                    SplitChoice::of(*split).name(),
                    choice.name()
                )));
            }
        }
        config.categories.clone()
    };
    let mut scenes = Vec::new();
    let mut index = 0u64;
    let mut per_domain = std::collections::BTreeMap::<Domain, usize>::new();
    for group in &config.scenes {
        for _ in 0..group.count {
            let k = per_domain.entry(group.domain).or_default();
            scenes.push(SceneSpec {
                scene_id: format!("{}-{:02}", group.domain, k),
                domain: group.domain,
                seed: config.seed,
                index,
                max_objects: group.objects,
                categories: pool.clone(),
                owed: Vec::new(),
                fridge: group.fridge,
            });
            *k += 1;
            index += 1;
        }
    }
    if let Some(b) = config.balance {
        posebench_scenes::balance::owe(&mut scenes, &catalog, b.per_category);
    }
    Ok(SuitePlan { config, path: path.to_owned(), catalog, scenes, warnings })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    fn write(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("posebench-suite-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn a_listed_pool_needs_no_split_and_a_split_pool_is_the_splits() {
        let scenes = "[[scenes]]\ndomain='household'\ncount=2\nobjects=3\n";
        let listed = resolve_suite(&write(
            "listed.toml",
            &format!("name='x'\nseed=1\ncategories=['mug', 'banana']\n{scenes}"),
        ))
        .unwrap();
        assert_eq!(listed.config.split, None);
        assert!(listed.scenes.iter().all(|s| s.categories == ["mug", "banana"]));
        let train =
            resolve_suite(&write("train.toml", &format!("name='x'\nseed=1\nsplit='train'\n{scenes}")))
                .unwrap();
        let names = train.catalog.category_names();
        for s in &train.scenes {
            assert!(!s.categories.is_empty());
            for c in &s.categories {
                assert!(names.iter().any(|(n, _, split)| n == c && *split == Split::Train), "{c}");
            }
        }
        // With both, a listed category of the split is fine.
        resolve_suite(&write(
            "both.toml",
            &format!("name='x'\nseed=1\nsplit='train'\ncategories=['banana']\n{scenes}"),
        ))
        .unwrap();
    }

    #[test]
    fn a_balanced_suite_owes_every_category_and_a_bad_quota_is_named() {
        let scenes = "[[scenes]]\ndomain='household'\ncount=4\nobjects=10\n";
        let plan = resolve_suite(&write(
            "balanced.toml",
            &format!(
                "name='x'\nseed=1\ncategories=['mug', 'banana', 'bowl']\n{scenes}[balance]\nper_category=2\n"
            ),
        ))
        .unwrap();
        for c in ["mug", "banana", "bowl"] {
            let n: usize = plan.scenes.iter().map(|s| s.owed.iter().filter(|o| *o == c).count()).sum();
            assert_eq!(n, 2, "{c}");
        }
        let plain =
            resolve_suite(&write("plain.toml", &format!("name='x'\nseed=1\ncategories=['mug']\n{scenes}")))
                .unwrap();
        assert!(plain.scenes.iter().all(|s| s.owed.is_empty()));
        let err = resolve_suite(&write(
            "zero.toml",
            &format!("name='x'\nseed=1\ncategories=['mug']\n{scenes}[balance]\nper_category=0\n"),
        ))
        .err()
        .unwrap()
        .to_string();
        assert!(
            err.contains("zero.toml") && err.contains("balance.per_category") && err.contains('0'),
            "{err}"
        );
        let err = resolve_suite(&write(
            "typo.toml",
            &format!("name='x'\nseed=1\ncategories=['mug']\n{scenes}[balance]\nper_categry=3\n"),
        ))
        .err()
        .unwrap()
        .to_string();
        assert!(err.contains("typo.toml") && err.contains("per_categry"), "{err}");
    }

    #[test]
    fn a_cooler_is_asked_for_by_supermarket_groups_only() {
        let group =
            |domain: &str| format!("[[scenes]]\ndomain='{domain}'\ncount=2\nobjects=30\nfridge=true\n");
        let plan = resolve_suite(&write(
            "fridge.toml",
            &format!(
                "name='x'\nseed=1\nsplit='zero_shot'\n{}[[scenes]]\ndomain='household'\ncount=1\nobjects=5\n",
                group("supermarket")
            ),
        ))
        .unwrap();
        assert_eq!(plan.scenes.iter().map(|s| s.fridge).collect::<Vec<_>>(), [true, true, false]);
        let err = resolve_suite(&write(
            "kitchen-fridge.toml",
            &format!("name='x'\nseed=1\nsplit='zero_shot'\n{}", group("household")),
        ))
        .err()
        .unwrap()
        .to_string();
        assert!(err.contains("kitchen-fridge.toml") && err.contains("scenes[0].fridge"), "{err}");
    }
}

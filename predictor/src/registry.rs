//! The predictors `posebench run --predictor ID` can build, by id.

use crate::settings::Settings;
use crate::{PosePredictor, flow, geometric};
use std::collections::BTreeMap;

/// Builds a predictor with settings, or says why it cannot.
pub type Configure = fn(&Settings) -> Result<Box<dyn PosePredictor>, String>;

/// A registered predictor: its description, and how to build it (the oracle is built by the
/// harness, which alone holds ground truth).
pub struct Entry {
    /// One line for `posebench predictors`.
    pub description: &'static str,
    /// Whether this is the oracle.
    pub oracle: bool,
    /// Constructor for non-oracle predictors.
    pub build: Option<fn() -> Box<dyn PosePredictor>>,
    /// Constructor with settings (a model folder, `KEY=VALUE`s), for predictors that take any.
    pub configure: Option<Configure>,
    /// The command-line flag of its `KEY=VALUE` settings (`--flow-set`), when it takes any.
    pub settings_flag: Option<&'static str>,
}

/// The registry, sorted by id.
pub fn registry() -> BTreeMap<&'static str, Entry> {
    let mut r = BTreeMap::new();
    r.insert(
        "geometric",
        Entry {
            description: "training-free: masked depth, outlier trim, support plane, minimum-area rectangle, category up axis",
            oracle: false,
            build: Some(|| Box::new(geometric::Geometric::default()) as Box<dyn PosePredictor>),
            configure: Some(geometric::configure),
            settings_flag: Some("--geometric-set"),
        },
    );
    r.insert(
        "flow",
        Entry {
            description: "OMNI-PoseX-style network alone: PointNet++ (two set-abstraction levels) + text, colour and masked-crop semantics, FiLM, rotation from a 6-D regression head (it beat the SO(3) flow head on validation; a `--flow-model` with the flow head integrates it, Heun 5 steps, 8 hypotheses), centre and size from its heads, then two passes of its refiner (the same network on the object seen from the current estimate: rotation and size); committed weights",
            oracle: false,
            build: Some(flow::build_committed),
            configure: Some(flow::configure),
            settings_flag: Some("--flow-set"),
        },
    );
    r.insert(
        flow::HYBRID_ID,
        Entry {
            description: "hybrid: the geometric fit's box, relabelled standing/lying by a flow network working in the fit's frame when 6 of 8 hypotheses agree (flow-v4); committed weights",
            oracle: false,
            build: Some(flow::build_hybrid),
            configure: Some(flow::configure_hybrid),
            settings_flag: Some("--flow-set"),
        },
    );
    r.insert(
        "oracle",
        Entry {
            description: "ORACLE: ground-truth pose and size with optional seeded noise (validates the harness; grasp upper bound)",
            oracle: true,
            build: None,
            configure: None,
            settings_flag: None,
        },
    );
    r
}

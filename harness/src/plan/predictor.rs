//! The predictor of a run, from `--predictor ID` and its settings, built through the registry:
//! a registry id (with `--flow-*` or `--geometric-set` settings when the entry takes them), the
//! oracle (with `--oracle-noise`), or an external process (`exec:`, `tcp:`).

use crate::plan::args::parse_noise;
use crate::run::options::PredictorChoice;
use posebench_predictor::exec::{ExecOptions, ExecPredictor};
use posebench_predictor::registry;
use posebench_predictor::settings::Settings;
use std::path::PathBuf;
use std::time::Duration;

/// What the command line says about the predictor.
#[derive(Clone, Debug, Default)]
pub struct PredictorArgs {
    /// `--predictor`.
    pub id: String,
    /// `--oracle-noise ROT_DEG,TRANS_M,SIZE_REL`.
    pub oracle_noise: Option<String>,
    /// `--flow-model DIR`.
    pub flow_model: Option<PathBuf>,
    /// `--flow-steps N`.
    pub flow_steps: Option<usize>,
    /// `--flow-hypotheses N`.
    pub flow_hypotheses: Option<usize>,
    /// `--flow-set KEY=VALUE`, in order.
    pub flow_set: Vec<String>,
    /// `--geometric-set KEY=VALUE`, in order.
    pub geometric_set: Vec<String>,
    /// `--predictor-timeout-s` (external predictors).
    pub timeout_s: f64,
    /// Where an external predictor's frame files go.
    pub work_dir: PathBuf,
}

/// A built predictor and whether it is the oracle.
pub struct BuiltPredictor {
    /// The predictor.
    pub choice: PredictorChoice,
    /// Whether it sees ground truth (labelled ORACLE everywhere).
    pub oracle: bool,
}

/// Builds the predictor, or says exactly what is wrong with the arguments (before anything runs).
pub fn build_predictor(a: &PredictorArgs) -> anyhow::Result<BuiltPredictor> {
    let reg = registry();
    let external = ExecPredictor::parse_id(&a.id);
    if !(a.timeout_s.is_finite() && a.timeout_s > 0.0) {
        anyhow::bail!("--predictor-timeout-s {}: must be a positive number of seconds", a.timeout_s);
    }
    for (flag, n) in [("--flow-steps", a.flow_steps), ("--flow-hypotheses", a.flow_hypotheses)] {
        if let Some(n) = n {
            anyhow::ensure!(n >= 1, "{flag} {n}: must be at least 1");
        }
    }
    // The settings each flag family gives, by the registry's settings flag.
    let mut flow = Settings { model_dir: a.flow_model.clone(), set: Vec::new() };
    flow.set.extend(a.flow_steps.map(|n| format!("steps={n}")));
    flow.set.extend(a.flow_hypotheses.map(|n| format!("hypotheses={n}")));
    flow.set.extend(a.flow_set.iter().cloned());
    let geometric = Settings { model_dir: None, set: a.geometric_set.clone() };
    let families = [
        ("--flow-set", "--flow-model, --flow-steps, --flow-hypotheses and --flow-set apply", flow),
        ("--geometric-set", "--geometric-set applies", geometric),
    ];
    let entry = reg.get(a.id.as_str());
    let takes = entry.and_then(|e| e.settings_flag);
    for (flag, what, settings) in &families {
        if !settings.is_empty() && takes != Some(*flag) {
            let owners: Vec<&str> =
                reg.iter().filter(|(_, e)| e.settings_flag == Some(*flag)).map(|(id, _)| *id).collect();
            anyhow::bail!("{what} to --predictor {} only, not to {:?}", owners.join(" or "), a.id);
        }
    }
    if a.oracle_noise.is_some() && !entry.is_some_and(|e| e.oracle) {
        anyhow::bail!("--oracle-noise applies to the oracle only, not to {:?}", a.id);
    }
    if let Some(endpoint) = external {
        let options = ExecOptions {
            timeout: Duration::from_secs_f64(a.timeout_s),
            max_restarts: 3,
            work_dir: a.work_dir.clone(),
        };
        let p = ExecPredictor::new(&a.id, endpoint, options);
        return Ok(BuiltPredictor { choice: PredictorChoice::Registry(Box::new(p)), oracle: false });
    }
    let Some(entry) = entry else {
        anyhow::bail!(
            "--predictor {:?}: unknown; available: {}, exec:<command>, tcp:<host>:<port>",
            a.id,
            reg.keys().copied().collect::<Vec<_>>().join(", ")
        );
    };
    if entry.oracle {
        let noise = match &a.oracle_noise {
            Some(s) => parse_noise(s).map_err(anyhow::Error::msg)?,
            None => Default::default(),
        };
        return Ok(BuiltPredictor { choice: PredictorChoice::Oracle(noise), oracle: true });
    }
    let given = families.iter().find(|(flag, _, s)| Some(*flag) == entry.settings_flag && !s.is_empty());
    let predictor = match (given, entry.configure, entry.build) {
        (Some((_, _, settings)), Some(configure), _) => configure(settings).map_err(anyhow::Error::msg)?,
        (_, _, Some(build)) => build(),
        _ => anyhow::bail!("{} cannot be built", a.id),
    };
    Ok(BuiltPredictor { choice: PredictorChoice::Registry(predictor), oracle: false })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    fn args(id: &str) -> PredictorArgs {
        PredictorArgs { id: id.into(), timeout_s: 30.0, ..Default::default() }
    }

    fn error(a: &PredictorArgs) -> String {
        match build_predictor(a) {
            Ok(_) => panic!("{a:?} was accepted"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn settings_reach_only_the_predictor_they_belong_to() {
        let e = error(&PredictorArgs { geometric_set: vec!["max_tilt_deg=5".into()], ..args("flow") });
        assert!(e.contains("--geometric-set applies to --predictor geometric only"), "{e}");
        let e = error(&PredictorArgs { flow_steps: Some(3), ..args("geometric") });
        assert!(e.contains("apply to --predictor flow or geometric+flow only"), "{e}");
        let e = error(&PredictorArgs { oracle_noise: Some("1,0.01,0".into()), ..args("geometric") });
        assert!(e.contains("--oracle-noise applies to the oracle only"), "{e}");
        let e = error(&PredictorArgs { flow_hypotheses: Some(0), ..args("flow") });
        assert!(e.contains("--flow-hypotheses 0: must be at least 1"), "{e}");
        let e = error(&PredictorArgs { flow_set: vec!["points=64".into()], ..args("flow") });
        assert!(e.contains("`points` is not an inference setting"), "{e}");
        let e = error(&PredictorArgs { geometric_set: vec!["tilt=3".into()], ..args("geometric") });
        assert!(e.contains("no field `tilt`"), "{e}");
        let e = error(&args("nope"));
        assert!(e.contains("unknown") && e.contains("geometric"), "{e}");
        let e = error(&PredictorArgs { timeout_s: 0.0, ..args("exec:true") });
        assert!(e.contains("--predictor-timeout-s"), "{e}");
    }

    #[test]
    fn registry_ids_the_oracle_and_external_processes_build() {
        let g = build_predictor(&PredictorArgs {
            geometric_set: vec!["max_tilt_deg=5".into()],
            ..args("geometric")
        })
        .unwrap();
        assert!(matches!(g.choice, PredictorChoice::Registry(ref p) if p.id() == "geometric") && !g.oracle);
        let o = build_predictor(&PredictorArgs { oracle_noise: Some("1,0.01,0".into()), ..args("oracle") })
            .unwrap();
        assert!(matches!(o.choice, PredictorChoice::Oracle(n) if n.rot_sigma_deg == 1.0) && o.oracle);
        let x = build_predictor(&args("exec:python3 client.py")).unwrap();
        assert!(matches!(x.choice, PredictorChoice::Registry(_)) && !x.oracle);
    }
}

//! `posebench train CONFIG.toml --out DIR`: train the flow-matching predictor on generated data.

use anyhow::Context;
use posebench::train::{TrainFile, generate};
use posebench_predictor::flow::train::{CurvePoint, fresh, rotation_error_deg, train};
use posebench_predictor::flow::{FlowPredictor, so3};
use posebench_render::{BackendChoice, Renderer};
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Training config (TOML; see `configs/flow.toml`).
    config: PathBuf,
    /// Output folder (flow.safetensors, flow.json, curve.md).
    #[arg(long)]
    out: PathBuf,
    /// Override `[train] steps` (e.g. a quick smoke test).
    #[arg(long)]
    steps: Option<usize>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("{}: cannot read", args.config.display()))?;
    let mut file: TrainFile =
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?;
    if let Some(s) = args.steps {
        file.train.steps = s;
    }
    posebench::train::models(&file.data).map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?;
    let mut renderer = Renderer::new(BackendChoice::from_env()?)?;
    let t = Instant::now();
    let config_dir = args.config.parent().unwrap_or(std::path::Path::new("."));
    let data = generate(&file, config_dir, &mut renderer)?;
    let data_s = t.elapsed().as_secs_f64();
    eprintln!(
        "posebench train: {} scenes, {} training and {} validation objects from {} train-split categories ({data_s:.1} s)",
        data.scenes,
        data.train.len(),
        data.validation.len(),
        data.categories.len()
    );
    let (varmap, net) = fresh(&file.model, file.train.seed)?;
    let t = Instant::now();
    let mut log = |p: &CurvePoint| {
        if p.step.is_multiple_of(100) {
            eprintln!(
                "step {:>5}: loss {:.4} (rotation {:.4}, translation {:.4}, size {:.4}) {:.0} s",
                p.step,
                p.loss,
                p.rotation_loss,
                p.translation_loss,
                p.size_loss,
                t.elapsed().as_secs_f64()
            );
        }
    };
    let curve = train(&varmap, &net, &file.model, &data.train, &file.train, &mut log)?;
    let train_s = t.elapsed().as_secs_f64();
    std::fs::create_dir_all(&args.out).with_context(|| format!("{}: cannot create", args.out.display()))?;
    let weights = args.out.join("flow.safetensors");
    varmap.save(&weights).with_context(|| format!("{}: cannot write", weights.display()))?;
    let predictor = FlowPredictor::from_net(net, file.model.clone());
    let val_err = rotation_error_deg(&predictor, &data.validation, 1)?;
    // Chance: a uniformly random rotation, scored with the same symmetry-aware error.
    let mut rng = posebench_core::rng::Rng::new(99);
    let chance = data
        .validation
        .iter()
        .map(|s| {
            let r = so3::uniform(&mut rng);
            so3::angle(&r, &so3::symmetric_target(&s.symmetry, &r, &s.rotation_f)).to_degrees()
        })
        .sum::<f64>()
        / data.validation.len().max(1) as f64;
    let meta = json!({
        "name": file.name,
        "model": file.model,
        "train": file.train,
        "data": file.data,
        "categories": data.categories,
        "n_train": data.train.len(),
        "n_validation": data.validation.len(),
        "validation_rot_err_deg": val_err,
        "chance_rot_err_deg": chance,
        "data_s": data_s,
        "train_s": train_s,
        "total_s": started.elapsed().as_secs_f64(),
        "command": format!("posebench train {} --out {}{}", args.config.display(), args.out.display(), args.steps.map(|s| format!(" --steps {s}")).unwrap_or_default()),
        "curve": curve,
    });
    let p = args.out.join("flow.json");
    posebench::fsutil::write_atomic(&p, &serde_json::to_vec_pretty(&meta)?)
        .with_context(|| format!("{}: cannot write", p.display()))?;
    let mut md = format!(
        "# Training curve — {}\n\n{} training objects, {} validation objects; {} steps, batch {}, {} draws; {train_s:.0} s.\nValidation rotation error {val_err:.1}° (chance {chance:.1}°).\n\n| step | loss | rotation | translation | size |\n|---:|---:|---:|---:|---:|\n",
        file.name,
        data.train.len(),
        data.validation.len(),
        file.train.steps,
        file.train.batch,
        file.train.draws
    );
    for c in curve.iter().filter(|c| c.step.is_multiple_of(100) || c.step == file.train.steps) {
        md.push_str(&format!(
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} |\n",
            c.step, c.loss, c.rotation_loss, c.translation_loss, c.size_loss
        ));
    }
    let p = args.out.join("curve.md");
    posebench::fsutil::write_atomic(&p, md.as_bytes())
        .with_context(|| format!("{}: cannot write", p.display()))?;
    println!(
        "trained {} in {:.0} s: validation rotation error {val_err:.1}° (chance {chance:.1}°) → {}",
        file.name,
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

//! `posebench train CONFIG.toml --out DIR` (or `--resume DIR`): train the flow-matching predictor on
//! generated data, in one sitting or several.
//!
//! `DIR` holds the training: `config.toml` (the configuration as resolved), `config_dir.txt` (the
//! folder its relative paths start from), `command.txt` (the command that started it),
//! `validate_every.txt` (the validation curve's schedule, kept by `--resume`), `checkpoint/` (the
//! variables, both Adam moments and the `TrainState`, written every `--checkpoint-every` steps and
//! when a sitting ends), `sittings.json` (each sitting's steps, seconds, steps/s and profile,
//! rewritten at every checkpoint: a killed sitting keeps its record up to its last checkpoint,
//! marked `interrupted`) and,
//! once every step is done, `flow.safetensors`, `flow.json` and `curve.md`. The samples are cached
//! in `--data` (default `DIR/data`). A resumed training continues from its checkpoint with the same
//! batches, draws and learning rate, so its weights are byte-identical to an uninterrupted one.

use anyhow::Context;
use posebench::train::{TrainFile, check_train, dataset, select};
use posebench_predictor::flow::train::{
    CurvePoint, TrainSample, Trainer, ValidationPoint, fresh, identity_error_deg, load_checkpoint,
    rotation_error_deg, save_checkpoint,
};
use posebench_predictor::flow::{Stage, so3};
use posebench_render::{BackendChoice, Renderer};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Training config (TOML; see `configs/flow.toml`). With `--resume`, optional: it must then be
    /// the configuration the training was started with.
    config: Option<PathBuf>,
    /// Output folder of a new training.
    #[arg(long, conflicts_with = "resume", required_unless_present = "resume")]
    out: Option<PathBuf>,
    /// Continue the training in this folder from its checkpoint.
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Override `[train] steps` (e.g. a quick smoke test).
    #[arg(long)]
    steps: Option<usize>,
    /// Where the generated samples are cached (default `DIR/data`); trainings of the same `[data]`
    /// and input configuration share it.
    #[arg(long, value_name = "DIR")]
    data: Option<PathBuf>,
    /// Steps between checkpoints.
    #[arg(long, default_value_t = 500)]
    checkpoint_every: usize,
    /// Steps between points of the validation curve (0: only at the end; default 1000, or with
    /// `--resume` the training's own).
    #[arg(long)]
    validate_every: Option<usize>,
    /// End this sitting (checkpointed, resumable) once this step is reached.
    #[arg(long, value_name = "STEP")]
    stop_at: Option<usize>,
    /// End this sitting (checkpointed, resumable) after this many seconds of training.
    #[arg(long, value_name = "SECONDS")]
    for_s: Option<f64>,
    /// Threads of the training loop's tensor kernels (default candle's: `RAYON_NUM_THREADS`, else
    /// every core). On the 2-core build machine one training runs 8.2 steps/s on two threads and 7.5
    /// on one, two side by side on one thread each 15.6 together: give each of several trainings
    /// `--threads 1` (`reports/flow.md`). The weights are byte-identical for any count; the data
    /// generation settles scenes on every core either way.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    threads: Option<u16>,
}

/// The `RAYON_NUM_THREADS` value `posebench train --threads N` must start with, where it is not
/// already the one in force (`None`: nothing to set).
pub fn threads_to_set(args: &Args) -> Option<u16> {
    let want = args.threads?;
    let current = std::env::var("RAYON_NUM_THREADS").ok().and_then(|v| v.trim().parse::<u16>().ok());
    (current != Some(want)).then_some(want)
}

/// Validation objects the validation curve is measured on (the first ones; the final error uses all).
const CURVE_VALIDATION: usize = 512;

fn read_config(path: &Path) -> anyhow::Result<TrainFile> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    posebench::fsutil::write_atomic(path, bytes).with_context(|| format!("{}: cannot write", path.display()))
}

/// The sittings' log of a training folder: empty when there is none yet; a log that is not a JSON
/// list is refused by name (it is written atomically, so only a hand edit can break it).
fn read_sittings(path: &Path) -> anyhow::Result<Vec<serde_json::Value>> {
    match std::fs::read(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(anyhow::anyhow!("{}: cannot read: {e}", path.display())),
        Ok(b) => serde_json::from_slice(&b).map_err(|e| {
            anyhow::anyhow!("{}: {e} (expected the list of the training's sittings)", path.display())
        }),
    }
}

/// Mean rotation error of a uniformly random rotation, scored as the model is.
fn chance_error_deg(samples: &[TrainSample]) -> f64 {
    let mut rng = posebench_core::rng::Rng::new(99);
    samples
        .iter()
        .map(|s| {
            let r = so3::uniform(&mut rng);
            so3::angle(&r, &so3::symmetric_target(&s.symmetry, &r, &s.rotation_f)).to_degrees()
        })
        .sum::<f64>()
        / samples.len().max(1) as f64
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let (dir, mut file, config_dir) = match (&args.resume, &args.out, &args.config) {
        (Some(dir), _, given) => {
            let saved = read_config(&dir.join("config.toml"))?;
            if let Some(c) = given {
                let mut want = read_config(c)?;
                want.train.steps = args.steps.unwrap_or(want.train.steps);
                anyhow::ensure!(
                    want == saved,
                    "{}: not the configuration {} was started with ({}); resume without a config or with that one",
                    c.display(),
                    dir.display(),
                    dir.join("config.toml").display()
                );
            }
            let config_dir = std::fs::read_to_string(dir.join("config_dir.txt"))
                .map(PathBuf::from)
                .unwrap_or_else(|_| PathBuf::from("."));
            (dir.clone(), saved, config_dir)
        }
        (None, Some(out), Some(c)) => {
            let mut f = read_config(c)?;
            if let Some(s) = args.steps {
                f.train.steps = s;
            }
            anyhow::ensure!(
                !out.join("checkpoint").exists(),
                "{}: holds a training already; continue it with --resume {}",
                out.display(),
                out.display()
            );
            let config_dir = c.parent().map(Path::to_path_buf).unwrap_or_default();
            let config_dir = if config_dir.as_os_str().is_empty() { PathBuf::from(".") } else { config_dir };
            std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
            write(&out.join("config.toml"), toml::to_string(&f)?.as_bytes())?;
            let abs = std::fs::canonicalize(&config_dir).unwrap_or(config_dir);
            write(&out.join("config_dir.txt"), abs.to_string_lossy().as_bytes())?;
            // The command that started it, for flow.json (a resumed sitting adds nothing to it).
            let command: Vec<String> =
                std::iter::once("posebench".to_owned()).chain(std::env::args().skip(1)).collect();
            write(&out.join("command.txt"), command.join(" ").as_bytes())?;
            (out.clone(), f, abs)
        }
        (None, _, None) => anyhow::bail!("posebench train: give CONFIG.toml with --out, or --resume DIR"),
        (None, None, Some(_)) => anyhow::bail!("posebench train: give --out DIR or --resume DIR"),
    };
    if args.resume.is_some()
        && let Some(s) = args.steps
    {
        file.train.steps = s;
    }
    posebench::train::models(&file.data).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    let config_path = args.config.clone().unwrap_or_else(|| dir.join("config.toml"));
    check_train(&file.train, &file.model).map_err(|e| anyhow::anyhow!("{}: {e}", config_path.display()))?;
    let cache = args.data.clone().unwrap_or_else(|| dir.join("data"));
    let mut renderer = Renderer::new(BackendChoice::from_env()?)?;
    let t = Instant::now();
    let (mut data, cached) = dataset(&file, &config_dir, &cache, &mut renderer)?;
    let data_s = t.elapsed().as_secs_f64();
    eprintln!(
        "posebench train: {} scenes, {} training and {} validation objects from {} train-split categories ({} in {data_s:.1} s)",
        data.scenes,
        data.train.len(),
        data.validation.len(),
        data.categories.len(),
        if cached {
            format!("read from {}", cache.display())
        } else {
            format!("generated into {}", cache.display())
        },
    );
    let all = (data.train.len(), data.validation.len());
    select(&mut data, &file.train, &file.model)
        .map_err(|e| anyhow::anyhow!("{}: {e}", config_path.display()))?;
    if (data.train.len(), data.validation.len()) != all {
        eprintln!(
            "posebench train: training on {} of them, validating on {} ({} categories left out, data_fraction {})",
            data.train.len(),
            data.validation.len(),
            file.train.leave_out_categories.len(),
            file.train.data_fraction
        );
    }
    let (varmap, net) = fresh(&file.model, file.train.seed)?;
    let mut trainer = Trainer::new(&varmap, &net, &file.model, &data.train, &file.train)?;
    if args.resume.is_some() {
        let cp = load_checkpoint(&dir).map_err(anyhow::Error::msg)?;
        anyhow::ensure!(
            cp.state.step <= file.train.steps,
            "{}: the checkpoint is at step {}, past the configuration's {} steps",
            dir.display(),
            cp.state.step,
            file.train.steps
        );
        trainer.resume(cp).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
        eprintln!("posebench train: resumed {} at step {}", dir.display(), trainer.step_count());
    }
    // The validation schedule is the training's: a resumed sitting keeps the first one's.
    let schedule_path = dir.join("validate_every.txt");
    let saved_every =
        std::fs::read_to_string(&schedule_path).ok().and_then(|t| t.trim().parse::<usize>().ok());
    let validate_every = args.validate_every.or(saved_every).unwrap_or(1000);
    write(&schedule_path, validate_every.to_string().as_bytes())?;
    let curve_val = &data.validation[..data.validation.len().min(CURVE_VALIDATION)];
    let first_step = trainer.step_count();
    // The sittings' log (timings are not part of the checkpoint, which must not depend on them).
    // The current sitting's record is rewritten at every checkpoint, so a sitting that is killed
    // leaves its steps and seconds up to its last checkpoint — the steps the next one resumes
    // after — and the log's steps and seconds stay each other's.
    let sittings_path = dir.join("sittings.json");
    let mut earlier = read_sittings(&sittings_path)?;
    for s in earlier.iter_mut().filter(|s| s["finished"] == json!(false)) {
        s["interrupted"] = json!(true);
    }
    // A checkpoint and, after it, the current sitting's record up to it; the log so far.
    let checkpoint =
        |trainer: &Trainer, sitting_s: f64, finished: bool| -> anyhow::Result<Vec<serde_json::Value>> {
            save_checkpoint(&dir, trainer).map_err(anyhow::Error::msg)?;
            let steps_run = trainer.step_count() - first_step;
            let mut all = earlier.clone();
            all.push(json!({
                "from_step": first_step,
                "to_step": trainer.step_count(),
                "data_s": data_s,
                "data_cached": cached,
                "train_s": sitting_s,
                "steps_per_s": steps_run as f64 / sitting_s.max(1e-9),
                "objects_per_s": (steps_run * file.train.batch) as f64 / sitting_s.max(1e-9),
                "profile": trainer.profile,
                "threads": rayon::current_num_threads(),
                "finished": finished,
            }));
            write(&sittings_path, &serde_json::to_vec_pretty(&all)?)?;
            Ok(all)
        };
    let t = Instant::now();
    let mut last_log = (first_step, Instant::now());
    while !trainer.done() {
        if args.stop_at.is_some_and(|s| trainer.step_count() >= s)
            || args.for_s.is_some_and(|s| t.elapsed().as_secs_f64() >= s)
        {
            break;
        }
        let point: Option<CurvePoint> = trainer.step()?;
        let step = trainer.step_count();
        if let Some(p) = point
            && step.is_multiple_of(100)
        {
            let rate = (step - last_log.0) as f64 / last_log.1.elapsed().as_secs_f64().max(1e-9);
            last_log = (step, Instant::now());
            eprintln!(
                "step {step:>6}: loss {:.4} (rotation {:.4}, translation {:.4}, size {:.4}) {rate:.2} steps/s, {:.0} s",
                p.loss,
                p.rotation_loss,
                p.translation_loss,
                p.size_loss,
                t.elapsed().as_secs_f64()
            );
        }
        if validate_every > 0 && step.is_multiple_of(validate_every) && !trainer.done() {
            let e = rotation_error_deg(&net, &file.model, curve_val, 1)?;
            eprintln!("step {step:>6}: validation rotation error {e:.1}° ({} objects)", curve_val.len());
            trainer.state_mut().validation.push(ValidationPoint { step, rotation_err_deg: e });
        }
        if step.is_multiple_of(args.checkpoint_every.max(1)) && !trainer.done() {
            checkpoint(&trainer, t.elapsed().as_secs_f64(), false)?;
        }
    }
    let sitting_s = t.elapsed().as_secs_f64();
    let steps_run = trainer.step_count() - first_step;
    let sittings = checkpoint(&trainer, sitting_s, true)?;
    if !trainer.done() {
        println!(
            "posebench train: sitting ended at step {} of {} ({steps_run} steps in {sitting_s:.0} s); continue with: posebench train --resume {}",
            trainer.step_count(),
            file.train.steps,
            dir.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let weights = dir.join("flow.safetensors");
    varmap.save(&weights).with_context(|| format!("{}: cannot write", weights.display()))?;
    let val_err = rotation_error_deg(&net, &file.model, &data.validation, 1)?;
    let chance = chance_error_deg(&data.validation);
    let state = trainer.state();
    let mut validation = state.validation.clone();
    validation.push(ValidationPoint { step: trainer.step_count(), rotation_err_deg: val_err });
    let total_train_s: f64 = sittings.iter().filter_map(|s| s["train_s"].as_f64()).sum();
    // The steps the logged seconds paid for: every step once, unless a sitting was killed between
    // writing a checkpoint and its record (then the steps of that window are not counted).
    let logged_steps: u64 =
        sittings.iter().filter_map(|s| Some(s["to_step"].as_u64()? - s["from_step"].as_u64()?)).sum();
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
        "train_s": total_train_s,
        "steps_per_s": logged_steps as f64 / total_train_s.max(1e-9),
        "sittings": sittings,
        "command": std::fs::read_to_string(dir.join("command.txt")).unwrap_or_default(),
        "curve": state.curve,
        "validation_curve": validation,
    });
    let mut meta = meta;
    if file.model.stage == Stage::Refine {
        meta["validation_input_rot_err_deg"] = json!(identity_error_deg(&data.validation));
    }
    write(&dir.join("flow.json"), &serde_json::to_vec_pretty(&meta)?)?;
    let mut md = format!(
        "# Training curve — {}\n\n{} training objects, {} validation objects; {} steps, batch {}, {} draws; {total_train_s:.0} s of training in {} sitting(s), {:.2} steps/s.\nValidation rotation error {val_err:.1}° (chance {chance:.1}°).\n\n| step | loss | rotation | translation | size | validation rotation error (°) |\n|---:|---:|---:|---:|---:|---:|\n",
        file.name,
        data.train.len(),
        data.validation.len(),
        file.train.steps,
        file.train.batch,
        file.train.draws,
        sittings.len(),
        logged_steps as f64 / total_train_s.max(1e-9),
    );
    if let Some(e) = meta["validation_input_rot_err_deg"].as_f64() {
        md.insert_str(
            md.find("\n\n| step").unwrap_or(md.len()),
            &format!(" A refiner: its validation objects are seen from estimates {e:.1}° off on average."),
        );
    }
    let every = (file.train.steps / 40).max(100).next_multiple_of(100);
    let validated = |step: usize| validation.iter().any(|v| v.step == step);
    for c in state.curve.iter().filter(|c| c.step.is_multiple_of(every) || validated(c.step)) {
        let v = validation
            .iter()
            .find(|v| v.step == c.step)
            .map_or(String::new(), |v| format!("{:.1}", v.rotation_err_deg));
        md.push_str(&format!(
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} | {v} |\n",
            c.step, c.loss, c.rotation_loss, c.translation_loss, c.size_loss
        ));
    }
    write(&dir.join("curve.md"), md.as_bytes())?;
    println!(
        "trained {} in {:.0} s: validation rotation error {val_err:.1}° (chance {chance:.1}°) → {}",
        file.name,
        started.elapsed().as_secs_f64(),
        dir.display()
    );
    Ok(ExitCode::SUCCESS)
}

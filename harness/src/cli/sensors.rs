//! `posebench sensors SUITE.toml`: how faithful the depth models and the segmenter are on a suite's
//! views, against the perfect render: fill rate and error of each depth model on object pixels by
//! distance, by surface finish and at depth edges; the segmenter's mask IoU, misses and merges.
//! Prints markdown tables; `--json FILE` writes the figures.

use anyhow::Context;
use posebench::analysis::sensor_stats::{DISTANCE_BINS_M, DepthStats, MaskStats, TARGET_RANGE_M, TruthView};
use posebench::fsutil::write_atomic;
use posebench::plan::suite::{DepthChoice, SegmenterChoice, resolve_suite};
use posebench::run::render::{SceneAssets, finish_map, render_scene, sensor_depth};
use posebench_render::segmenter::segment;
use posebench_render::sensor::DepthModel;
use posebench_render::{BackendChoice, RenderParams, Renderer};
use posebench_scenes::{SettleParams, generate_scene};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Sub-pixel disparity RMS of a D4xx on a well-textured target (Intel's D400 tuning guide).
const D435_SUBPIXEL_RMS_PX: f64 = 0.08;

#[derive(clap::Args)]
pub struct Args {
    /// The suite file.
    suite: PathBuf,
    /// Depth models to measure (repeatable; default: kinect, stereo, learned-stereo).
    #[arg(long = "depth-model", value_enum)]
    depth_models: Vec<DepthChoice>,
    /// Segmenter to measure.
    #[arg(long, value_enum, default_value = "degraded")]
    segmenter: SegmenterChoice,
    /// Measure only the first N scenes.
    #[arg(long)]
    scenes: Option<usize>,
    /// Write the figures as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let plan = resolve_suite(&args.suite)?;
    for w in &plan.warnings {
        tracing::warn!("{w}");
    }
    let choices = if args.depth_models.is_empty() {
        vec![DepthChoice::Kinect, DepthChoice::Stereo, DepthChoice::LearnedStereo]
    } else {
        args.depth_models.clone()
    };
    let models: Vec<(DepthChoice, DepthModel)> = choices.iter().map(|c| (*c, c.model())).collect();
    let segmenter = args.segmenter.model();
    let mut renderer = Renderer::new(BackendChoice::from_env()?)?;
    let started = Instant::now();
    let mut depth: Vec<DepthStats> = vec![DepthStats::default(); models.len()];
    let mut time_s = vec![0.0f64; models.len()];
    let mut masks = MaskStats::default();
    let (mut n_views, mut failures, mut fb_sum) = (0usize, 0usize, 0.0f64);
    let params = RenderParams::default();
    for spec in plan.scenes.iter().take(args.scenes.unwrap_or(usize::MAX)) {
        let _span = tracing::info_span!("scene", scene_id = %spec.scene_id).entered();
        let scene = match generate_scene(spec, &plan.catalog, &SettleParams::default()) {
            Ok(s) => s,
            Err(e) => {
                failures += 1;
                eprintln!("error: {e}");
                continue;
            }
        };
        let assets = SceneAssets::resolve(&scene, &plan.catalog).map_err(anyhow::Error::msg)?;
        let views = render_scene(&mut renderer, &scene, &assets, &params, &DepthModel::Perfect)?;
        let category: BTreeMap<u32, String> =
            scene.objects.iter().map(|o| (o.instance_id, o.category.clone())).collect();
        for (index, v) in views.iter().enumerate() {
            n_views += 1;
            let finish = finish_map(&scene, &v.view.instance_hxw);
            let k = &v.camera.intrinsics;
            for (m, (_, model)) in models.iter().enumerate() {
                let baseline = match model {
                    DepthModel::Kinect(p) => p.baseline_m,
                    DepthModel::Stereo(p) => p.baseline_m,
                    DepthModel::LearnedStereo(p) => p.baseline_m,
                    DepthModel::Perfect => 0.05,
                };
                let truth = TruthView {
                    width: v.view.width as usize,
                    depth_hxw_m: &v.view.depth_hxw_m,
                    instance_hxw: &v.view.instance_hxw,
                    finish_hxw: &finish,
                    rgb_hxwx3: &v.view.rgb_hxwx3,
                    fb_px_m: k.fx_px * baseline,
                };
                let t = Instant::now();
                let reading = sensor_depth(
                    &mut renderer,
                    &scene,
                    &assets,
                    (&v.camera, index),
                    &v.view,
                    &params,
                    model,
                )?
                .unwrap_or_else(|| v.view.depth_hxw_m.clone());
                time_s[m] += t.elapsed().as_secs_f64();
                depth[m].add_view(&truth, &reading);
                if m == 0 {
                    fb_sum += k.fx_px * 0.05; // the D435's baseline, for its reference column
                }
            }
            // The segmenter sees what it sees in `posebench run` (the same seed per view).
            let seed = posebench::run::observe::view_seed(scene.seed, spec.index, index);
            let (w, h) = (v.view.width as usize, v.view.height as usize);
            let found = segment(&v.view.instance_hxw, w, h, &v.view.visib_fract, &category, &segmenter, seed);
            masks.add_view(&v.view.instance_hxw, &v.view.visib_fract, &found);
        }
        eprintln!("{:<16} {} views", scene.scene_id, views.len());
    }
    let fb = fb_sum / n_views.max(1) as f64;
    print_tables(&plan.config.name, n_views, &choices, &depth, &time_s, &masks, args.segmenter, fb);
    if let Some(file) = &args.json {
        let models_json: Vec<_> = choices
            .iter()
            .zip(&depth)
            .zip(&time_s)
            .map(|((c, d), t)| {
                json!({
                    "depth_model": c.name(),
                    "seconds_per_view": t / n_views.max(1) as f64,
                    "by_distance": d.by_distance.iter().zip(DISTANCE_BINS_M).map(|(cell, lo)| json!({"from_m": lo, "figures": cell.row()})).collect::<Vec<_>>(),
                    "by_surface": d.by_surface.iter().map(|(k, cell)| (k.to_string(), json!(cell.row()))).collect::<BTreeMap<_, _>>(),
                    "edges": d.edges.row(),
                    "all_pixels": d.all_pixels.row(),
                })
            })
            .collect();
        let (mean_all, mean_found) = masks.mean_iou();
        let out = json!({
            "suite": plan.config.name,
            "views": n_views,
            "target_range_m": TARGET_RANGE_M,
            "depth": models_json,
            "segmenter": {
                "model": args.segmenter.name(),
                "objects": masks.ious.len(),
                "mean_iou": mean_all,
                "mean_iou_found": mean_found,
                "iou_quantiles_10_25_50_75_90": masks.quantiles(),
                "by_size_total_missed": masks.by_size,
                "by_visibility_total_missed": masks.by_visibility,
                "merged": masks.merged,
            },
        });
        write_atomic(file, &serde_json::to_vec_pretty(&out)?)
            .with_context(|| format!("{}: cannot write", file.display()))?;
    }
    eprintln!("{n_views} views, {:.1} s", started.elapsed().as_secs_f64());
    Ok(if failures > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS })
}

#[allow(clippy::too_many_arguments)]
fn print_tables(
    suite: &str,
    n_views: usize,
    choices: &[DepthChoice],
    depth: &[DepthStats],
    time_s: &[f64],
    masks: &MaskStats,
    seg: SegmenterChoice,
    fb: f64,
) {
    println!("## {suite}: {n_views} views\n");
    println!("### Depth on object pixels, by distance\n");
    println!(
        "fill: readings / pixels; outliers: readings off by > 5 %; RMS and σ_d over the other readings;"
    );
    println!("D435 RMS: z² · {D435_SUBPIXEL_RMS_PX} px / (f · B) at the bin's middle (Intel's figure).\n");
    println!("robust σ_d: 1.4826 · median |disparity error| of all readings (the figure comparable with a");
    println!("flat-target RMS such as Intel's).\n");
    println!(
        "| model | distance, m | pixels | fill | outliers | RMS, mm | σ_d, px | robust σ_d, px | median rel. err. | D435 RMS, mm |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (c, d) in choices.iter().zip(depth) {
        for (b, cell) in d.by_distance.iter().enumerate() {
            let lo = DISTANCE_BINS_M[b];
            let hi = DISTANCE_BINS_M.get(b + 1).copied();
            let mid = hi.map_or(lo + 0.4, |h| 0.5 * (lo + h));
            let r = cell.row();
            if r.pixels == 0 {
                continue;
            }
            println!(
                "| {} | {} | {} | {:.1} % | {:.1} % | {:.2} | {:.3} | {:.3} | {:.2} % | {:.2} |",
                c.name(),
                hi.map_or(format!("≥ {lo:.1}"), |h| format!("{lo:.1}–{h:.1}")),
                r.pixels,
                100.0 * r.fill,
                100.0 * r.outlier_rate,
                r.rms_mm,
                r.rms_disparity_px,
                r.robust_disparity_px,
                r.median_rel_pct,
                mid * mid * D435_SUBPIXEL_RMS_PX / fb * 1e3,
            );
        }
    }
    println!(
        "\n### Depth on object pixels at {:.1}–{:.1} m, by surface; edges; every pixel of the view\n",
        TARGET_RANGE_M[0], TARGET_RANGE_M[1]
    );
    println!("| model | surface | pixels | fill | outliers | RMS, mm | median rel. err. |");
    println!("|---|---|---:|---:|---:|---:|---:|");
    for (c, d) in choices.iter().zip(depth) {
        let rows = d.by_surface.iter().map(|(k, cell)| (k.to_string(), cell.row())).chain([
            ("depth edges (objects)".to_owned(), d.edges.row()),
            ("all pixels".to_owned(), d.all_pixels.row()),
        ]);
        for (name, r) in rows {
            println!(
                "| {} | {} | {} | {:.1} % | {:.1} % | {:.2} | {:.2} % |",
                c.name(),
                name,
                r.pixels,
                100.0 * r.fill,
                100.0 * r.outlier_rate,
                r.rms_mm,
                r.median_rel_pct
            );
        }
    }
    println!("\n| model | time per view, s |\n|---|---:|");
    for (c, t) in choices.iter().zip(time_s) {
        println!("| {} | {:.3} |", c.name(), t / n_views.max(1) as f64);
    }
    let (mean_all, mean_found) = masks.mean_iou();
    let q = masks.quantiles();
    println!("\n### Segmenter `{}` against the visible masks\n", seg.name());
    println!(
        "{} objects (visible ≥ 20 px): mean IoU {:.3} (missed and merged count 0), {:.3} over found objects; \
         IoU quantiles 10/25/50/75/90 %: {:.2} / {:.2} / {:.2} / {:.2} / {:.2}; merged into a neighbour: {} ({:.1} %).\n",
        masks.ious.len(),
        mean_all,
        mean_found,
        q[0],
        q[1],
        q[2],
        q[3],
        q[4],
        masks.merged,
        100.0 * masks.merged as f64 / masks.ious.len().max(1) as f64
    );
    println!("| objects | total | missed |\n|---|---:|---:|");
    for (name, [n, m]) in ["small (< 32² px)", "medium", "large (> 96² px)"].iter().zip(masks.by_size) {
        println!("| {name} | {n} | {:.1} % |", 100.0 * m as f64 / n.max(1) as f64);
    }
    for (name, [n, m]) in
        ["visible < 30 %", "visible 30–60 %", "visible ≥ 60 %"].iter().zip(masks.by_visibility)
    {
        println!("| {name} | {n} | {:.1} % |", 100.0 * m as f64 / n.max(1) as f64);
    }
}

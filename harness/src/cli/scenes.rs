//! `posebench scenes SUITE.toml --out DIR`: generate and settle the suite's scenes, one JSON file per
//! scene (`DIR/scenes/<scene_id>/scene.json`, deterministic byte for byte) and `DIR/summary.json`
//! (counts, categories, and the timings, kept out of the scene files).

use anyhow::Context;
use posebench::fsutil::write_atomic;
use posebench::images::{depth_to_mm, write_npy_f32, write_rgb_png, write_u16_png};
use posebench::plan::suite::{DepthChoice, parse_resolution, resolve_suite};
use posebench::run::render::{SceneAssets, apply_rgb_camera, render_scene};
use posebench_core::Scene;
use posebench_render::camera::Resolution;
use posebench_render::material::{MULTI_HUED_SPREAD, chroma_spread};
use posebench_render::sensor::DepthModel;
use posebench_render::{BackendChoice, RenderParams, Renderer};
use posebench_scenes::{Catalog, SettleParams, generate_scene};
use serde_json::json;
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// The suite file.
    suite: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Also render every camera of every scene: `<view>_rgb.png`, `<view>_depth.png` (16-bit mm),
    /// `<view>_depth.npy` (f32 m), `<view>_mask.png` (16-bit instance ids), `<view>_nocs.png`, and
    /// `cameras.json` (intrinsics, poses, visible fractions).
    #[arg(long)]
    render: bool,
    /// RGB resolution, `640x480` or `1280x720` (default: the suite's `[perception]`).
    #[arg(long, value_parser = parse_resolution)]
    resolution: Option<Resolution>,
    /// Depth-sensor model for the extra `<view>_depth_<model>.*` files (with --render).
    #[arg(long, value_enum, default_value = "perfect")]
    depth_model: DepthChoice,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let plan = resolve_suite(&args.suite)?;
    for w in &plan.warnings {
        tracing::warn!("{w}");
    }
    let params = SettleParams::default();
    let mut renderer = if args.render { Some(Renderer::new(BackendChoice::from_env()?)?) } else { None };
    if let Some(r) = &renderer {
        println!("render adapter: {}", r.adapter_name());
    }
    let depth_model = args.depth_model.model();
    let started = Instant::now();
    let mut rows = Vec::new();
    let mut failures = 0;
    let mut categories = BTreeSet::new();
    let mut spreads: Vec<f64> = Vec::new();
    let resolution = args.resolution.unwrap_or(plan.config.perception.resolution);
    for spec in &plan.scenes {
        let _span = tracing::info_span!("scene", scene_id = %spec.scene_id).entered();
        let t = Instant::now();
        match generate_scene(spec, &plan.catalog, &params) {
            Ok(scene) => {
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let file = args.out.join("scenes").join(&scene.scene_id).join("scene.json");
                let bytes = serde_json::to_vec_pretty(&scene).context("serialising a scene")?;
                write_atomic(&file, &bytes).with_context(|| format!("{}: cannot write", file.display()))?;
                categories.extend(scene.objects.iter().map(|o| o.category.clone()));
                let mut render_ms = 0.0;
                if let Some(r) = renderer.as_mut() {
                    let t = Instant::now();
                    let dir = args.out.join("scenes").join(&scene.scene_id);
                    spreads.extend(write_renders(
                        r,
                        &scene,
                        &plan.catalog,
                        &depth_model,
                        args.depth_model,
                        resolution,
                        &dir,
                    )?);
                    render_ms = t.elapsed().as_secs_f64() * 1e3;
                }
                println!(
                    "{:<16} {:>3} objects  {:>2} removed  {:>4} steps  {}  {:>7.1} ms",
                    scene.scene_id,
                    scene.objects.len(),
                    scene.removed.len(),
                    scene.settle_steps,
                    if scene.settled { "settled" } else { "at cap " },
                    ms
                );
                rows.push(json!({
                    "scene_id": scene.scene_id, "domain": scene.domain, "objects": scene.objects.len(),
                    "removed": scene.removed.len(), "settle_steps": scene.settle_steps, "settled": scene.settled,
                    "time_ms": ms, "render_ms": render_ms,
                }));
            }
            Err(e) => {
                failures += 1;
                tracing::error!("{e}");
                eprintln!("error: {e}");
                rows.push(
                    json!({ "scene_id": spec.scene_id, "domain": spec.domain, "error": e.to_string() }),
                );
            }
        }
    }
    let total_ms = started.elapsed().as_secs_f64() * 1e3;
    let summary = json!({
        "suite": plan.config.name,
        "seed": plan.config.seed,
        "scenes": rows,
        "n_scenes": plan.scenes.len(),
        "n_failed": failures,
        "categories": categories,
        "n_categories": categories.len(),
        "settle_params": format!("{params:?}"),
        "total_time_ms": total_ms,
        "appearance": renderer.is_some().then(|| appearance(&spreads)),
    });
    let file = args.out.join("summary.json");
    write_atomic(&file, &serde_json::to_vec_pretty(&summary)?)
        .with_context(|| format!("{}: cannot write", file.display()))?;
    if renderer.is_some() && !spreads.is_empty() {
        let multi = spreads.iter().filter(|&&s| s > MULTI_HUED_SPREAD).count();
        println!(
            "appearance: {multi} of {} rendered objects multi-hued ({:.1} %, chromaticity spread > {MULTI_HUED_SPREAD})",
            spreads.len(),
            100.0 * multi as f64 / spreads.len() as f64
        );
    }
    println!(
        "{} scenes, {} categories, {} failed, {:.1} s",
        plan.scenes.len(),
        categories.len(),
        failures,
        total_ms / 1e3
    );
    Ok(if failures > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS })
}

/// Chromaticity spread of the rendered objects (one value per object and view with ≥ 100 lit
/// visible pixels): how many are multi-hued, and the quartiles.
fn appearance(spreads: &[f64]) -> serde_json::Value {
    let mut s = spreads.to_vec();
    s.sort_by(f64::total_cmp);
    let q = |p: f64| s.get(((s.len().max(1) - 1) as f64 * p).round() as usize).copied();
    let multi = s.iter().filter(|&&x| x > MULTI_HUED_SPREAD).count();
    json!({
        "objects": s.len(),
        "multi_hued": multi,
        "fraction_multi_hued": if s.is_empty() { 0.0 } else { multi as f64 / s.len() as f64 },
        "threshold": MULTI_HUED_SPREAD,
        "chroma_spread_quartiles": [q(0.25), q(0.5), q(0.75)],
    })
}

fn write_renders(
    renderer: &mut Renderer,
    scene: &Scene,
    catalog: &Catalog,
    depth_model: &DepthModel,
    arg: DepthChoice,
    resolution: Resolution,
    dir: &std::path::Path,
) -> anyhow::Result<Vec<f64>> {
    let assets = SceneAssets::resolve(scene, catalog).map_err(anyhow::Error::msg)?;
    // Rendered without the colour sensor first, so that the appearance figures measure texture,
    // not noise; the sensor is applied before anything is written.
    let params = RenderParams { resolution, nocs: true, ..Default::default() };
    let clean = RenderParams { rgb_camera: None, ..params.clone() };
    let mut views = render_scene(renderer, scene, &assets, &clean, depth_model)?;
    let mut cameras = Vec::new();
    let mut spreads = Vec::new();
    for (k, v) in views.iter_mut().enumerate() {
        let mut spread = serde_json::Map::new();
        for o in &scene.objects {
            if let Some(s) = chroma_spread(&v.view.rgb_hxwx3, &v.view.instance_hxw, o.instance_id) {
                spread.insert(o.instance_id.to_string(), json!(s));
                spreads.push(s);
            }
        }
        if let Some(c) = &params.rgb_camera {
            apply_rgb_camera(c, scene, k, &mut v.view);
        }
        let (w, h) = (v.view.width, v.view.height);
        let name = &v.camera.name;
        let path = |suffix: &str| dir.join(format!("{name}_{suffix}"));
        let io = |p: std::path::PathBuf| move |e| anyhow::anyhow!("{}: cannot write: {e}", p.display());
        write_rgb_png(&path("rgb.png"), w, h, &v.view.rgb_hxwx3).map_err(io(path("rgb.png")))?;
        write_u16_png(&path("depth.png"), w, h, &depth_to_mm(&v.view.depth_hxw_m))
            .map_err(io(path("depth.png")))?;
        write_npy_f32(&path("depth.npy"), h as usize, w as usize, &v.view.depth_hxw_m)
            .map_err(io(path("depth.npy")))?;
        let ids: Vec<u16> = v.view.instance_hxw.iter().map(|&i| i.min(u32::from(u16::MAX)) as u16).collect();
        write_u16_png(&path("mask.png"), w, h, &ids).map_err(io(path("mask.png")))?;
        write_rgb_png(&path("nocs.png"), w, h, &v.view.nocs_hxwx3).map_err(io(path("nocs.png")))?;
        if let Some(d) = &v.sensor_depth_m {
            let model = arg.name();
            let (png, npy) = (format!("depth_{model}.png"), format!("depth_{model}.npy"));
            write_u16_png(&path(&png), w, h, &depth_to_mm(d)).map_err(io(path(&png)))?;
            write_npy_f32(&path(&npy), h as usize, w as usize, d).map_err(io(path(&npy)))?;
        }
        cameras.push(json!({
            "name": name,
            "intrinsics": v.camera.intrinsics,
            "world_from_camera": v.camera.world_from_camera,
            "visib_fract": v.view.visib_fract,
            "chroma_spread": spread,
            "adapter": renderer.adapter_name(),
        }));
    }
    let file = dir.join("cameras.json");
    write_atomic(&file, &serde_json::to_vec_pretty(&cameras)?)
        .with_context(|| format!("{}: cannot write", file.display()))?;
    Ok(spreads)
}

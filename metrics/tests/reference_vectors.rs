//! Data-driven check of every reference case in `shared/metrics/vectors/public/` (computed by the
//! original cutoop, bop_toolkit, VOCap and NOCS code; provenance and tolerances in its README).
//! Each boundary has one `check`; every mismatch is collected and reported at once.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3};
use posebench_core::{OrientedBox, Pose, SymLabel};
use posebench_metrics::add::{ModelPoints, bop_re_deg, bop_te_m, box_surface_lattice};
use posebench_metrics::aggregate::{PoseErrors, average_precision};
use posebench_metrics::nocs::{
    NocsConfig, NocsImage, NocsIou, degree_cm, degree_cm_map, iou_3d, linspace_0_1_101,
};
use posebench_metrics::rotation::geodesic_deg;
use posebench_metrics::ycb::{YCB_MAX_M, vocap_auc};
use posebench_metrics::{
    AggregateOptions, ClassMetrics, InstanceRecord, MissingPolicy, RotErrorKind, Summary, aggregate, box_iou,
    instance_errors,
};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::PathBuf;

const DEG_TOL: f64 = 1e-5;
const TIGHT_TOL: f64 = 1e-9;
const AP_TOL: f64 = 1e-7;
const NOCS_AP_TOL: f64 = 1e-6;

fn vectors_dir() -> PathBuf {
    let shared = std::env::var_os("POSEBENCH_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared"));
    shared.join("metrics/vectors/public")
}

fn load(name: &str) -> Value {
    let path = vectors_dir().join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[derive(Default)]
struct Report {
    failures: Vec<String>,
    checked: usize,
}

impl Report {
    fn check(&mut self, what: &str, got: f64, expected: f64, tol: f64) {
        self.checked += 1;
        let ok = (got.is_nan() && expected.is_nan()) || (got - expected).abs() <= tol;
        if !ok {
            self.failures.push(format!(
                "{what}: got {got:e}, expected {expected:e} (|Δ| = {:e}, tol {tol:e})",
                (got - expected).abs()
            ));
        }
    }

    fn check_json(&mut self, what: &str, got: f64, expected: &Value, tol: f64) {
        match expected.as_f64() {
            Some(e) => self.check(what, got, e, tol),
            None => {
                self.checked += 1;
                if !got.is_nan() {
                    self.failures.push(format!("{what}: got {got}, expected null"));
                }
            }
        }
    }

    fn check_bool(&mut self, what: &str, got: bool, expected: bool) {
        self.checked += 1;
        if got != expected {
            self.failures.push(format!("{what}: got {got}, expected {expected}"));
        }
    }

    fn finish(self, name: &str) {
        assert!(self.checked > 0, "{name}: nothing was checked");
        assert!(
            self.failures.is_empty(),
            "{name}: {} of {} checks failed:\n{}",
            self.failures.len(),
            self.checked,
            self.failures.join("\n")
        );
        eprintln!("{name}: {} checks passed", self.checked);
    }
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn mat3(v: &Value) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| f(&v[i][j]))
}

fn mat4(v: &Value) -> Matrix4<f64> {
    Matrix4::from_fn(|i, j| f(&v[i][j]))
}

fn vec3(v: &Value) -> Vector3<f64> {
    Vector3::new(f(&v[0]), f(&v[1]), f(&v[2]))
}

fn oriented_box(v: &Value) -> OrientedBox {
    OrientedBox {
        pose: Pose::new(Rotation3::from_matrix_unchecked(mat3(&v["R"])), vec3(&v["t"])),
        size_m: vec3(&v["size"]),
    }
}

struct Case {
    id: i64,
    class: u32,
    sym: SymLabel,
    gt: OrientedBox,
    pred: OrientedBox,
    expected: Value,
    sym_name: String,
}

fn cases() -> Vec<Case> {
    let doc = load("omni6dpose_cases.json");
    doc["cases"]
        .as_array()
        .expect("cases array")
        .iter()
        .map(|c| Case {
            id: c["id"].as_i64().expect("id"),
            class: c["class_label"].as_u64().expect("class_label") as u32,
            sym: serde_json::from_value(c["sym_label"].clone()).expect("sym_label"),
            gt: oriented_box(&c["gt"]),
            pred: oriented_box(&c["pred"]),
            expected: c["expected"].clone(),
            sym_name: c["sym"].as_str().expect("sym").to_owned(),
        })
        .collect()
}

#[test]
fn per_case_values_match_cutoop_and_bop_toolkit() {
    let mut r = Report::default();
    for c in cases() {
        let e = &c.expected;
        let id = c.id;
        r.checked += 1;
        if c.sym.group().to_string() != c.sym_name {
            r.failures.push(format!("case {id}: symmetry name {} != {}", c.sym.group(), c.sym_name));
        }
        let bench = instance_errors(&c.gt, &c.pred, c.sym, RotErrorKind::Benchmark);
        let precise = instance_errors(&c.gt, &c.pred, c.sym, RotErrorKind::Precise);
        let cal = mat3(&e["calibrated_pred_R"]);
        r.check(
            &format!("case {id} calibrated_pred_R"),
            (bench.calibrated_rotation - cal).abs().max(),
            0.0,
            TIGHT_TOL,
        );
        r.check_json(&format!("case {id} rot_err_deg"), bench.rot_err_deg, &e["rot_err_deg"], DEG_TOL);
        r.check_json(
            &format!("case {id} rot_err_deg_precise"),
            precise.rot_err_deg,
            &e["rot_err_deg_precise"],
            DEG_TOL,
        );
        let nosym = geodesic_deg(c.gt.pose.rotation.matrix(), c.pred.pose.rotation.matrix());
        r.check_json(&format!("case {id} rot_err_deg_nosym"), nosym, &e["rot_err_deg_nosym"], DEG_TOL);
        r.check_json(&format!("case {id} trans_err_cm"), bench.trans_err_cm, &e["trans_err_cm"], TIGHT_TOL);
        r.check_json(&format!("case {id} iou"), bench.iou, &e["iou"], TIGHT_TOL);
        r.check_json(
            &format!("case {id} iou_uncalibrated"),
            box_iou(&c.gt, &c.pred),
            &e["iou_uncalibrated"],
            TIGHT_TOL,
        );

        let lattice = box_surface_lattice(&c.gt.size_m, 5);
        r.check(&format!("case {id} n_model_points"), lattice.len() as f64, f(&e["n_model_points"]), 0.0);
        let sum: Vector3<f64> = lattice.iter().sum();
        r.check(
            &format!("case {id} model_points_sum"),
            (sum - vec3(&e["model_points_sum"])).abs().max(),
            0.0,
            1e-12,
        );
        let model = ModelPoints::new(lattice).expect("points");
        let add = model.add_m(&c.gt.pose, &c.pred.pose);
        let adds = model.adds_m(&c.gt.pose, &c.pred.pose);
        r.check_json(&format!("case {id} diameter_m"), model.diameter_m(), &e["diameter_m"], TIGHT_TOL);
        r.check_json(&format!("case {id} add_m"), add, &e["add_m"], TIGHT_TOL);
        r.check_json(&format!("case {id} adds_m"), adds, &e["adds_m"], TIGHT_TOL);
        let add_or_adds = if c.sym.group().is_symmetric() { adds } else { add };
        r.check_json(&format!("case {id} add_or_adds_m"), add_or_adds, &e["add_or_adds_m"], TIGHT_TOL);
        r.check_bool(
            &format!("case {id} add_lt_10pct_diam"),
            add < 0.1 * model.diameter_m(),
            e["add_lt_10pct_diam"].as_bool() == Some(true),
        );
        r.check_bool(
            &format!("case {id} adds_lt_10pct_diam"),
            adds < 0.1 * model.diameter_m(),
            e["adds_lt_10pct_diam"].as_bool() == Some(true),
        );
        r.check_json(
            &format!("case {id} bop_re_deg"),
            bop_re_deg(c.gt.pose.rotation.matrix(), c.pred.pose.rotation.matrix()),
            &e["bop_re_deg"],
            DEG_TOL,
        );
        r.check_json(
            &format!("case {id} bop_te_m"),
            bop_te_m(&c.gt.pose.translation_m, &c.pred.pose.translation_m),
            &e["bop_te_m"],
            TIGHT_TOL,
        );
    }
    r.finish("per-case");
}

/// Where the per-case values that feed the aggregation come from.
#[derive(Clone, Copy, PartialEq)]
enum Source {
    /// posebench's own per-case criteria: the end-to-end check.
    Ours(RotErrorKind),
    /// The reference's per-case values (`expected.*`): checks the aggregation alone, which the README
    /// promises to 1e-9 "from the same per-case values".
    Reference(RotErrorKind),
}

fn records(cases: &[Case], source: Source, single_class: bool, scores: bool) -> Vec<InstanceRecord<u32>> {
    cases
        .iter()
        .map(|c| {
            let errors = match source {
                Source::Ours(kind) => {
                    let e = instance_errors(&c.gt, &c.pred, c.sym, kind);
                    PoseErrors { rot_err_deg: e.rot_err_deg, trans_err_cm: e.trans_err_cm, iou: e.iou }
                }
                Source::Reference(kind) => PoseErrors {
                    rot_err_deg: f(&c.expected
                        [if kind == RotErrorKind::Precise { "rot_err_deg_precise" } else { "rot_err_deg" }]),
                    trans_err_cm: f(&c.expected["trans_err_cm"]),
                    iou: f(&c.expected["iou"]),
                },
            };
            InstanceRecord {
                class: if single_class { 0 } else { c.class },
                errors: Some(errors),
                detect_score: scores.then(|| f(&c.expected["detect_score"])),
            }
        })
        .collect()
}

fn check_summary(
    r: &mut Report,
    what: &str,
    got: &Summary,
    expected: &Value,
    tol: f64,
    ap_tol: f64,
    deg_tol: f64,
) {
    let got = serde_json::to_value(got).expect("summary serialises");
    let got_keys: Vec<&String> = got.as_object().expect("object").keys().collect();
    let want_keys: Vec<&String> = expected.as_object().expect("object").keys().collect();
    let mut g = got_keys.clone();
    let mut w = want_keys.clone();
    g.sort();
    w.sort();
    r.checked += 1;
    if g != w {
        r.failures.push(format!("{what}: keys {g:?} != {w:?}"));
    }
    for (key, want) in expected.as_object().expect("object") {
        let have = &got[key];
        let tol = if key.contains("_ap_") {
            ap_tol
        } else if key == "deg_mean" {
            deg_tol
        } else {
            tol
        };
        match (want, have) {
            (Value::Array(ws), Value::Array(hs)) => {
                for (k, (w, h)) in ws.iter().zip(hs).enumerate() {
                    r.check_json(&format!("{what}.{key}[{k}]"), f(h), w, tol);
                }
            }
            (Value::Null, Value::Null) => r.checked += 1,
            (w, h) => r.check_json(&format!("{what}.{key}"), f(h), w, tol),
        }
    }
}

fn check_class(r: &mut Report, what: &str, got: &ClassMetrics, want: &Value, deg_tol: f64) {
    r.check_json(&format!("{what}.iou_mean"), got.iou_mean, &want["iou_mean"], TIGHT_TOL);
    r.check_json(&format!("{what}.deg_mean"), got.deg_mean, &want["deg_mean"], deg_tol);
    r.check_json(&format!("{what}.sht_mean"), got.sht_mean, &want["sht_mean"], TIGHT_TOL);
    for k in 0..3 {
        r.check_json(&format!("{what}.iou_acc[{k}]"), got.iou_acc[k], &want["iou_acc"][k], TIGHT_TOL);
        r.check_json(&format!("{what}.iou_auc[{k}]"), got.iou_auc[k], &want["iou_auc"][k]["auc"], TIGHT_TOL);
    }
    for k in 0..4 {
        r.check_json(&format!("{what}.pose_acc[{k}]"), got.pose_acc[k], &want["pose_acc"][k], TIGHT_TOL);
        r.check_json(&format!("{what}.pose_auc[{k}]"), got.vus[k], &want["pose_auc"][k]["auc"], TIGHT_TOL);
    }
    r.check_json(&format!("{what}.deg_auc"), got.deg_auc, &want["deg_auc"]["auc"], TIGHT_TOL);
    r.check_json(&format!("{what}.sht_auc"), got.sht_auc, &want["sht_auc"]["auc"], TIGHT_TOL);
}

/// Tolerance of a class-mean "Deg" computed from our own per-case errors. For rotations equal to
/// the ground truth, cutoop's per-case Deg is arccos of a cosine one or two ulps below 1, i.e.
/// 1.2e-6° or 1.7e-6° instead of 0, after its `sRTdestruct` round trip (division by a LAPACK
/// `cbrt(det)`); the README's per-case tolerance (1e-5°) allows this, and averaged over a class of
/// ≥ 6 cases it stays below 1e-7°. From the reference's own per-case values the mean matches to 1e-9.
const DEG_MEAN_FROM_OWN_CASES_TOL: f64 = 1e-7;

fn check_aggregates(source: Source) {
    let doc = load("omni6dpose_aggregate.json");
    let o = &doc["omni6dpose"];
    let cases = cases();
    let mut r = Report::default();
    let (bench_src, precise_src, deg_tol) = match source {
        Source::Ours(_) => (
            Source::Ours(RotErrorKind::Benchmark),
            Source::Ours(RotErrorKind::Precise),
            DEG_MEAN_FROM_OWN_CASES_TOL,
        ),
        Source::Reference(_) => {
            (Source::Reference(RotErrorKind::Benchmark), Source::Reference(RotErrorKind::Precise), TIGHT_TOL)
        }
    };

    let bench = aggregate(&records(&cases, bench_src, false, false), &AggregateOptions::default());
    check_summary(
        &mut r,
        "benchmark",
        &Summary::from(&bench.class_means),
        &o["benchmark"]["summary"],
        TIGHT_TOL,
        AP_TOL,
        deg_tol,
    );
    check_class(
        &mut r,
        "benchmark.full.class_means",
        &bench.class_means,
        &o["benchmark"]["full"]["class_means"],
        deg_tol,
    );
    for (label, want) in o["benchmark"]["full"]["class_metrics"].as_object().expect("class_metrics") {
        let k: u32 = label.parse().expect("label");
        check_class(&mut r, &format!("benchmark.class_metrics[{k}]"), &bench.per_class[&k], want, deg_tol);
        r.check(
            &format!("class_counts[{k}]"),
            bench.per_class[&k].n_instances as f64,
            f(&doc["class_counts"][label]),
            0.0,
        );
    }

    let precise = aggregate(&records(&cases, precise_src, false, false), &AggregateOptions::default());
    check_summary(
        &mut r,
        "variant_precise_rot_error",
        &Summary::from(&precise.class_means),
        &o["variant_precise_rot_error"]["summary"],
        TIGHT_TOL,
        AP_TOL,
        deg_tol,
    );

    let single = aggregate(&records(&cases, bench_src, true, false), &AggregateOptions::default());
    check_summary(
        &mut r,
        "variant_single_class",
        &Summary::from(&single.class_means),
        &o["variant_single_class"]["summary"],
        TIGHT_TOL,
        AP_TOL,
        deg_tol,
    );

    let det = &o["variant_with_detect_scores"];
    let gt_counts: BTreeMap<u32, usize> = det["gt_n_objects"]
        .as_object()
        .expect("gt_n_objects")
        .iter()
        .map(|(k, v)| (k.parse().expect("label"), v.as_u64().expect("count") as usize))
        .collect();
    let with_ap = aggregate(
        &records(&cases, bench_src, false, true),
        &AggregateOptions { missing: MissingPolicy::Fail, gt_counts: Some(gt_counts) },
    );
    check_summary(
        &mut r,
        "variant_with_detect_scores",
        &Summary::from(&with_ap.class_means),
        &det["summary"],
        TIGHT_TOL,
        AP_TOL,
        deg_tol,
    );
    for (label, want) in det["class_metrics_ap"].as_object().expect("class_metrics_ap") {
        let k: u32 = label.parse().expect("label");
        let m = &with_ap.per_class[&k];
        for i in 0..3 {
            r.check_json(
                &format!("class {k} iou_ap[{i}]"),
                m.iou_ap.expect("ap")[i],
                &want["iou_ap"][i],
                AP_TOL,
            );
        }
        for i in 0..4 {
            r.check_json(
                &format!("class {k} pose_ap[{i}]"),
                m.pose_ap.expect("ap")[i],
                &want["pose_ap"][i],
                AP_TOL,
            );
        }
    }
    r.finish(match source {
        Source::Ours(_) => "aggregate from posebench's per-case values",
        Source::Reference(_) => "aggregate from the reference per-case values",
    });
}

#[test]
fn aggregates_from_reference_cases_match_to_1e_9() {
    check_aggregates(Source::Reference(RotErrorKind::Benchmark));
}

#[test]
fn aggregates_end_to_end_match_cutoop_class_means() {
    check_aggregates(Source::Ours(RotErrorKind::Benchmark));
}

#[test]
fn ycb_video_add_auc_matches_vocap() {
    let doc = load("omni6dpose_aggregate.json");
    let cases = cases();
    let mut r = Report::default();
    let mut distances: BTreeMap<&str, Vec<(u32, f64)>> = BTreeMap::new();
    for c in &cases {
        let model = ModelPoints::new(box_surface_lattice(&c.gt.size_m, 5)).expect("points");
        let add = model.add_m(&c.gt.pose, &c.pred.pose);
        let adds = model.adds_m(&c.gt.pose, &c.pred.pose);
        distances.entry("add_m").or_default().push((c.class, add));
        distances.entry("adds_m").or_default().push((c.class, adds));
        distances
            .entry("add_or_adds_m")
            .or_default()
            .push((c.class, if c.sym.group().is_symmetric() { adds } else { add }));
    }
    for (key, ds) in &distances {
        let want = &doc["add_adds_ycb_auc"][*key];
        let all: Vec<f64> = ds.iter().map(|d| d.1).collect();
        r.check_json(
            &format!("{key}.auc_pooled_all_cases"),
            vocap_auc(&all, YCB_MAX_M).unwrap_or(f64::NAN),
            &want["auc_pooled_all_cases"],
            TIGHT_TOL,
        );
        r.check_json(
            &format!("{key}.mean_m"),
            all.iter().sum::<f64>() / all.len() as f64,
            &want["mean_m"],
            TIGHT_TOL,
        );
        let lt2 = all.iter().filter(|&&d| d < 0.02).count() as f64 / all.len() as f64;
        r.check_json(&format!("{key}.frac_lt_2cm"), lt2, &want["frac_lt_2cm"], TIGHT_TOL);
        let mut per_class = Vec::new();
        for (label, w) in want["auc_per_class"].as_object().expect("per class") {
            let k: u32 = label.parse().expect("label");
            let class: Vec<f64> = ds.iter().filter(|d| d.0 == k).map(|d| d.1).collect();
            let auc = vocap_auc(&class, YCB_MAX_M).unwrap_or(f64::NAN);
            per_class.push(auc);
            r.check_json(&format!("{key}.auc_per_class[{k}]"), auc, w, TIGHT_TOL);
        }
        let mean = per_class.iter().sum::<f64>() / per_class.len() as f64;
        r.check_json(
            &format!("{key}.auc_mean_over_classes"),
            mean,
            &want["auc_mean_over_classes"],
            TIGHT_TOL,
        );
    }
    r.finish("ycb");
}

fn nocs_images(doc: &Value) -> Vec<NocsImage> {
    let vecs = |v: &Value| v.as_array().expect("array").iter().map(vec3).collect::<Vec<_>>();
    let mats = |v: &Value| v.as_array().expect("array").iter().map(mat4).collect::<Vec<_>>();
    let ids = |v: &Value| {
        v.as_array().expect("array").iter().map(|x| x.as_u64().expect("id") as usize).collect::<Vec<_>>()
    };
    doc["images"]
        .as_array()
        .expect("images")
        .iter()
        .map(|im| NocsImage {
            gt_class_ids: ids(&im["gt_class_ids"]),
            gt_rts: mats(&im["gt_RTs"]),
            gt_scales: vecs(&im["gt_scales"]),
            gt_handle_visibility: im["gt_handle_visibility"]
                .as_array()
                .expect("hv")
                .iter()
                .map(|x| x.as_i64().expect("hv"))
                .collect(),
            pred_class_ids: ids(&im["pred_class_ids"]),
            pred_rts: mats(&im["pred_RTs"]),
            pred_scales: vecs(&im["pred_scales"]),
            pred_scores: im["pred_scores"].as_array().expect("scores").iter().map(f).collect(),
        })
        .collect()
}

#[test]
fn nocs_pairs_and_map_match_the_original_code() {
    let doc = load("nocs_map.json");
    let names: Vec<String> = doc["meta"]["synset_names"]
        .as_array()
        .expect("names")
        .iter()
        .map(|s| s.as_str().expect("name").to_owned())
        .collect();
    let images = nocs_images(&doc);
    let mut r = Report::default();
    for (im, raw) in images.iter().zip(doc["images"].as_array().expect("images")) {
        let id = &raw["image_id"];
        for p in 0..im.pred_class_ids.len() {
            for g in 0..im.gt_class_ids.len() {
                let (pn, gn) = (&names[im.pred_class_ids[p]], &names[im.gt_class_ids[g]]);
                let hv = im.gt_handle_visibility[g];
                for (variant, key) in [
                    (NocsIou::OriginalAxis0, "expected_original"),
                    (NocsIou::Axis1, "expected_axis1_variant"),
                ] {
                    let iou = iou_3d(
                        &im.pred_rts[p],
                        &im.gt_rts[g],
                        &im.pred_scales[p],
                        &im.gt_scales[g],
                        hv,
                        pn,
                        gn,
                        variant,
                    );
                    r.check_json(
                        &format!("image {id} {key} iou[{p}][{g}]"),
                        iou,
                        &raw[key]["iou3d_pred_x_gt"][p][g],
                        TIGHT_TOL,
                    );
                }
                let [deg, cm] = degree_cm(&im.pred_rts[p], &im.gt_rts[g], gn, hv);
                let want = &raw["expected_original"]["deg_cm_pred_x_gt"][p][g];
                r.check_json(&format!("image {id} deg[{p}][{g}]"), deg, &want[0], TIGHT_TOL);
                r.check_json(&format!("image {id} cm[{p}][{g}]"), cm, &want[1], TIGHT_TOL);
            }
        }
    }
    for (variant, key) in
        [(NocsIou::OriginalAxis0, "aggregate_original"), (NocsIou::Axis1, "aggregate_axis1_variant")]
    {
        let want = &doc[key];
        let config = NocsConfig { synset_names: names.clone(), iou: variant, ..NocsConfig::default() };
        let res = degree_cm_map(&images, &config);
        for (k, t) in want["iou_thres_list"].as_array().expect("list").iter().enumerate() {
            r.check(&format!("{key} iou_thres_list[{k}]"), res.iou_thresholds[k], f(t), 0.0);
        }
        for (c, row) in want["iou_3d_aps"].as_array().expect("aps").iter().enumerate() {
            for (k, w) in row.as_array().expect("row").iter().enumerate() {
                r.check_json(&format!("{key} iou_3d_aps[{c}][{k}]"), res.iou_3d_aps[c][k], w, NOCS_AP_TOL);
            }
        }
        for (c, rows) in want["pose_aps"].as_array().expect("aps").iter().enumerate() {
            for (d, row) in rows.as_array().expect("rows").iter().enumerate() {
                for (s, w) in row.as_array().expect("row").iter().enumerate() {
                    r.check_json(
                        &format!("{key} pose_aps[{c}][{d}][{s}]"),
                        res.pose_aps[c][d][s],
                        w,
                        NOCS_AP_TOL,
                    );
                }
            }
        }
        r.check(
            &format!("{key} mAP_3DIoU50"),
            res.map_iou(0.5).unwrap_or(f64::NAN),
            f(&want["summary"]["mAP_3DIoU50"]),
            NOCS_AP_TOL,
        );
        r.check(
            &format!("{key} mAP_10deg_5cm"),
            res.map_pose(10.0, 5.0).unwrap_or(f64::NAN),
            f(&want["summary"]["mAP_10deg_5cm"]),
            NOCS_AP_TOL,
        );
    }
    assert_eq!(linspace_0_1_101().len(), 101);
    r.finish("nocs");
}

/// Guards that the test data itself can catch a broken grid: a one-point shift of the AUC@25 grid
/// must move the number past tolerance.
#[test]
fn a_grid_off_by_one_point_is_caught() {
    use posebench_metrics::grid::Range;
    let cases = cases();
    let ious: Vec<f64> =
        cases.iter().map(|c| instance_errors(&c.gt, &c.pred, c.sym, RotErrorKind::Benchmark).iou).collect();
    let auc = |r: Range| {
        let ts = r.midpoints();
        ts.iter().map(|&t| ious.iter().filter(|&&i| i > t).count() as f64 / ious.len() as f64).sum::<f64>()
            * r.weight()
    };
    let good = auc(Range::new(0.25, 1.0, 0.075));
    let broken = auc(Range::new(0.25, 1.0 + 0.075, 0.075));
    assert!((good - broken).abs() > 1e-3, "a one-point grid change must be visible");
    // And the AP helper on a hand case: TP, FP, TP of 4 GTs → (1 + 2/3)/4.
    let e = |iou| PoseErrors { rot_err_deg: 0.0, trans_err_cm: 0.0, iou };
    let ap = average_precision(&[(0.9, e(0.9)), (0.8, e(0.1)), (0.7, e(0.9))], 4, |x| x.iou >= 0.5);
    assert!((ap - (1.0 + 2.0 / 3.0) / 4.0).abs() < 1e-7);
}

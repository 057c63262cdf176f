//! `report.html`: one self-contained file (no network, images inlined): the headline table, accuracy
//! curves (IoU, rotation, translation), per-category bars, thumbnails of every view with ground-truth
//! (green) and predicted (red) boxes, and the trend of recorded runs when a history file exists.

use crate::report::markdown::{SMALL_N, articulated_line, grasp_line};
use crate::report::metrics::{GraspBin, Headline, MetricsFile};
use crate::report::stability::{StabilitySection, plotted_series, stability_header, stability_row};
use crate::run::result::ObjectResult;
use crate::run::thumbnails::Thumbnail;
use base64::Engine;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// An SVG line chart of accuracy curves: `(name, colour, points)` with x in `[0, x_max]`, y in [0, 1].
/// One chart series: name, colour, points.
type Series<'a> = (&'a str, &'a str, Vec<(f64, f64)>);

fn curve_svg(title: &str, x_label: &str, x_max: f64, series: &[Series<'_>]) -> String {
    let (w, h, l, b) = (360.0, 220.0, 40.0, 30.0);
    let px = |x: f64| l + x / x_max * (w - l - 10.0);
    let py = |y: f64| h - b - y * (h - b - 20.0);
    let mut s = format!(r#"<svg width="{w}" height="{h}" role="img"><title>{}</title>"#, esc(title));
    let _ = write!(
        s,
        r#"<text x="{}" y="14" font-size="13" text-anchor="middle">{}</text>"#,
        w / 2.0,
        esc(title)
    );
    let _ = write!(
        s,
        r##"<line x1="{l}" y1="{}" x2="{}" y2="{}" stroke="#333"/><line x1="{l}" y1="20" x2="{l}" y2="{}" stroke="#333"/>"##,
        py(0.0),
        w - 10.0,
        py(0.0),
        py(0.0)
    );
    for k in 0..=4 {
        let y = k as f64 / 4.0;
        let _ = write!(
            s,
            r##"<text x="{}" y="{}" font-size="10" text-anchor="end">{y:.2}</text><line x1="{l}" y1="{}" x2="{}" y2="{}" stroke="#ddd"/>"##,
            l - 4.0,
            py(y) + 3.0,
            py(y),
            w - 10.0,
            py(y)
        );
        let x = x_max * k as f64 / 4.0;
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" font-size="10" text-anchor="middle">{x:.1}</text>"#,
            px(x),
            h - b + 14.0
        );
    }
    let _ = write!(
        s,
        r#"<text x="{}" y="{}" font-size="11" text-anchor="middle">{}</text>"#,
        w / 2.0,
        h - 2.0,
        esc(x_label)
    );
    for (i, (name, color, pts)) in series.iter().enumerate() {
        let path: Vec<String> = pts.iter().map(|(x, y)| format!("{:.1},{:.1}", px(*x), py(*y))).collect();
        let _ = write!(
            s,
            r#"<polyline fill="none" stroke="{color}" stroke-width="2" points="{}"/>"#,
            path.join(" ")
        );
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" font-size="11" fill="{color}">{}</text>"#,
            w - 120.0,
            34.0 + 14.0 * i as f64,
            esc(name)
        );
    }
    s.push_str("</svg>");
    s
}

/// Fraction of objects passing at each threshold (missing predictions never pass).
fn accuracy(
    objects: &[ObjectResult],
    x_max: f64,
    pass: impl Fn(&ObjectResult, f64) -> bool,
) -> Vec<(f64, f64)> {
    let n = objects.len().max(1) as f64;
    (0..=100)
        .map(|k| {
            let x = x_max * k as f64 / 100.0;
            (x, objects.iter().filter(|o| pass(o, x)).count() as f64 / n)
        })
        .collect()
}

/// Horizontal bars per category (or domain) for two metrics (×100), each with its 95 % interval
/// as a whisker when `intervals_95` has one; rows are labelled with their object count, and counts
/// under [`SMALL_N`] are flagged (red, †): their numbers move with one object.
fn bars_svg(what: &str, rows_of: &BTreeMap<String, Headline>) -> String {
    let rows = rows_of.len();
    let (w, row_h, l) = (620.0, 18.0, 190.0);
    let h = 44.0 + rows as f64 * row_h;
    let mut s = format!(r#"<svg width="{w}" height="{h}" role="img"><title>per-{what} scores</title>"#);
    let _ = write!(
        s,
        r##"<text x="10" y="14" font-size="13">Per {what}: AUC@50 (blue) and VUS@5°5cm (orange), ×100, whiskers: 95 % interval; (n) objects, † n &lt; {SMALL_N}</text>"##
    );
    let span = w - l - 80.0;
    for (i, (name, m)) in rows_of.iter().enumerate() {
        let y = 30.0 + i as f64 * row_h;
        let n = m.n_objects as u64;
        let small = n < SMALL_N;
        let a = m.value("AUC_IoU50").unwrap_or(0.0);
        let v = m.value("VUS_5d5cm").unwrap_or(0.0);
        let _ = write!(
            s,
            r##"<text x="{}" y="{}" font-size="11" text-anchor="end" fill="{}">{} ({n}){}</text><rect x="{l}" y="{y}" width="{:.1}" height="7" fill="#3b6fd4"/><rect x="{l}" y="{}" width="{:.1}" height="7" fill="#e8893a"/><text x="{}" y="{}" font-size="10">{:.1} / {:.1}</text>"##,
            l - 6.0,
            y + 11.0,
            if small { "#c0392b" } else { "#222" },
            esc(name),
            if small { " †" } else { "" },
            a * span,
            y + 8.0,
            v * span,
            l + span + 4.0,
            y + 11.0,
            a * 100.0,
            v * 100.0
        );
        for (key, dy) in [("AUC_IoU50", 3.5), ("VUS_5d5cm", 11.5)] {
            if let Some([lo, hi]) = m.interval(key) {
                let (x0, x1, yy) = (l + lo * span, l + hi * span, y + dy);
                let _ = write!(
                    s,
                    r##"<line x1="{x0:.1}" y1="{yy:.1}" x2="{x1:.1}" y2="{yy:.1}" stroke="#222" stroke-width="1"/><line x1="{x0:.1}" y1="{:.1}" x2="{x0:.1}" y2="{:.1}" stroke="#222"/><line x1="{x1:.1}" y1="{:.1}" x2="{x1:.1}" y2="{:.1}" stroke="#222"/>"##,
                    yy - 2.5,
                    yy + 2.5,
                    yy - 2.5,
                    yy + 2.5
                );
            }
        }
    }
    s.push_str("</svg>");
    s
}

/// Grasp success (tier 1) per pose-error bin, with the 95 % Wilson interval as a whisker.
fn grasp_bins_svg(title: &str, unit: &str, bins: &[GraspBin], tier_lines: bool) -> String {
    let (w, h, l, b) = (420.0, 220.0, 40.0, 40.0);
    let n = bins.len().max(1) as f64;
    let slot = (w - l - 10.0) / n;
    let plot_h = h - b - 36.0;
    let y_of = |r: f64| 36.0 + plot_h * (1.0 - r);
    let mut s = format!(r#"<svg width="{w}" height="{h}" role="img"><title>{}</title>"#, esc(title));
    let _ = write!(s, r#"<text x="10" y="14" font-size="13">{}</text>"#, esc(title));
    for r in [0.0, 0.5, 1.0] {
        let _ = write!(
            s,
            r##"<line x1="{l}" x2="{}" y1="{y:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" font-size="10" text-anchor="end">{:.0}%</text>"##,
            w - 10.0,
            l - 4.0,
            y_of(r) + 3.0,
            r * 100.0,
            y = y_of(r)
        );
    }
    for (i, bin) in bins.iter().enumerate() {
        let x = l + i as f64 * slot;
        let from = bin.from;
        let label = match bin.to {
            Some(to) => format!("{from}–{to}"),
            None => format!("≥{from}"),
        };
        let n_trials = bin.n_trials;
        if let Some(rate) = bin.rate {
            let [lo, hi] = bin.ci95;
            let cx = x + slot / 2.0;
            let _ = write!(
                s,
                r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#3b6fd4"/><line x1="{cx:.1}" x2="{cx:.1}" y1="{:.1}" y2="{:.1}" stroke="#222"/>"##,
                x + slot * 0.15,
                y_of(rate),
                slot * 0.7,
                plot_h * rate,
                y_of(hi),
                y_of(lo)
            );
        }
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{}" font-size="10" text-anchor="middle">{}</text><text x="{:.1}" y="{}" font-size="9" text-anchor="middle">n={n_trials}</text>"#,
            x + slot / 2.0,
            h - b + 14.0,
            esc(&label),
            x + slot / 2.0,
            h - b + 26.0
        );
    }
    // The later tiers as lines over the bars (lifted), one colour each, with a legend.
    let colours = [
        ("held", "#7a4fb0"),
        ("survived_tug", "#d4833b"),
        ("transported", "#2a9d5b"),
        ("placed_upright", "#c43b3b"),
    ];
    for (k, (tier, colour)) in colours.iter().enumerate().filter(|_| tier_lines) {
        let points: Vec<String> = bins
            .iter()
            .enumerate()
            .filter(|(_, bin)| bin.n_trials > 0)
            .filter_map(|(i, bin)| {
                bin.tiers
                    .get(*tier)
                    .map(|t| format!("{:.1},{:.1}", l + (i as f64 + 0.5) * slot, y_of(t.rate)))
            })
            .collect();
        if !points.is_empty() {
            let _ = write!(
                s,
                r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="2"/>"#,
                points.join(" ")
            );
        }
        let _ = write!(
            s,
            r#"<rect x="{:.1}" y="19" width="8" height="8" fill="{colour}"/><text x="{:.1}" y="27" font-size="9">{}</text>"#,
            l + k as f64 * 80.0,
            l + 10.0 + k as f64 * 80.0,
            esc(&tier.replace('_', " "))
        );
    }
    let _ = write!(
        s,
        r#"<text x="{}" y="{}" font-size="11" text-anchor="middle">{}</text></svg>"#,
        w / 2.0,
        h - 4.0,
        esc(unit)
    );
    s
}

/// A line chart of one series over frames, y from 0 to the series' maximum (a gap where a value is
/// missing).
fn frames_svg(title: &str, y_label: &str, color: &str, pts: &[(usize, Option<f64>)]) -> String {
    let (w, h, l, b) = (420.0, 200.0, 46.0, 30.0);
    let x_max = pts.iter().map(|p| p.0).max().unwrap_or(1).max(1) as f64;
    let y_max = pts.iter().filter_map(|p| p.1).fold(0.0f64, f64::max).max(1e-9) * 1.1;
    let px = |x: f64| l + x / x_max * (w - l - 10.0);
    let py = |y: f64| h - b - y / y_max * (h - b - 22.0);
    let mut s = format!(r#"<svg width="{w}" height="{h}" role="img"><title>{}</title>"#, esc(title));
    let _ = write!(s, r#"<text x="10" y="14" font-size="13">{}</text>"#, esc(title));
    for k in 0..=4 {
        let y = y_max * k as f64 / 4.0;
        let _ = write!(
            s,
            r##"<line x1="{l}" x2="{}" y1="{:.1}" y2="{:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" font-size="10" text-anchor="end">{y:.2}</text>"##,
            w - 10.0,
            py(y),
            py(y),
            l - 4.0,
            py(y) + 3.0
        );
        let x = x_max * k as f64 / 4.0;
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{}" font-size="10" text-anchor="middle">{x:.0}</text>"#,
            px(x),
            h - b + 14.0
        );
    }
    // Runs of consecutive frames with a value, one polyline each.
    let mut runs: Vec<Vec<String>> = vec![Vec::new()];
    let mut last: Option<usize> = None;
    for (x, y) in pts {
        match y {
            Some(y) if last.is_none_or(|l| l + 1 == *x) => {
                if let Some(r) = runs.last_mut() {
                    r.push(format!("{:.1},{:.1}", px(*x as f64), py(*y)));
                }
            }
            Some(y) => runs.push(vec![format!("{:.1},{:.1}", px(*x as f64), py(*y))]),
            None => runs.push(Vec::new()),
        }
        last = y.map(|_| *x);
    }
    for r in runs.iter().filter(|r| !r.is_empty()) {
        let _ = write!(
            s,
            r#"<polyline fill="none" stroke="{color}" stroke-width="2" points="{}"/>"#,
            r.join(" ")
        );
        for p in r {
            let (x, y) = p.split_once(',').unwrap_or(("0", "0"));
            let _ = write!(s, r#"<circle cx="{x}" cy="{y}" r="2.5" fill="{color}"/>"#);
        }
    }
    let _ = write!(
        s,
        r#"<text x="{}" y="{}" font-size="11" text-anchor="middle">frame</text><text x="12" y="{}" font-size="11" transform="rotate(-90 12 {})" text-anchor="middle">{}</text></svg>"#,
        w / 2.0,
        h - 4.0,
        h / 2.0,
        h / 2.0,
        esc(y_label)
    );
    s
}

/// The stability section: the table (run, domains, categories) and the plotted object's errors
/// frame by frame.
fn stability_html(st: &StabilitySection, objects: &[ObjectResult]) -> String {
    let mut s = String::from("<h2>Temporal stability</h2>");
    let _ = write!(
        s,
        "<p>Residual between each estimated frame-to-frame change and the true one, modulo the object's symmetry; a flip is a rotation residual above {}°. Macro means over categories, with 95 % intervals.</p><table>",
        st.flip_threshold_deg
    );
    let mut rows = vec![stability_header(""), stability_row("all (macro mean over categories)", &st.summary)];
    rows.extend(st.per_domain.iter().map(|(d, n)| stability_row(d, n)));
    rows.extend(st.per_category.iter().map(|(c, n)| stability_row(c, n)));
    for (i, row) in rows.iter().enumerate() {
        let tag = if i == 0 { "th" } else { "td" };
        s.push_str("<tr>");
        for c in row {
            let _ = write!(s, "<{tag}>{}</{tag}>", esc(c));
        }
        s.push_str("</tr>");
    }
    s.push_str("</table>");
    if let Some(p) = &st.plotted {
        let series = plotted_series(p, objects);
        let _ = write!(
            s,
            "<p>Errors over the frames of one object: {} instance {} ({}), among those evaluated in the most frames the one of median rotation jitter.</p><div>",
            esc(&p.scene_id),
            p.instance_id,
            esc(&p.category)
        );
        let rot: Vec<(usize, Option<f64>)> = series.iter().map(|(f, r, _)| (*f, *r)).collect();
        let cm: Vec<(usize, Option<f64>)> = series.iter().map(|(f, _, t)| (*f, *t)).collect();
        s.push_str(&frames_svg("Rotation error per frame", "degrees", "#c0392b", &rot));
        s.push_str(&frames_svg("Translation error per frame", "cm", "#27ae60", &cm));
        s.push_str("</div>");
    }
    s
}

/// The report. `history`: recorded summaries, oldest first.
pub fn report_html(
    title: &str,
    headline_md: &str,
    metrics: &MetricsFile,
    objects: &[ObjectResult],
    thumbnails: &[Thumbnail],
    history: &[Value],
) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>body{{font-family:sans-serif;margin:24px;color:#222}}table{{border-collapse:collapse;margin:8px 0}}td,th{{border:1px solid #ccc;padding:3px 8px;text-align:right}}th:first-child,td:first-child{{text-align:left}}.grid{{display:flex;flex-wrap:wrap;gap:10px}}.grid figure{{margin:0}}figcaption{{font-size:11px}}svg{{background:#fafafa;margin:6px}}</style></head><body>",
        esc(title)
    );
    let _ = write!(s, "<h1>{}</h1>", esc(title));
    // The headline table, from the Markdown one.
    s.push_str("<table>");
    for (i, line) in headline_md.lines().enumerate() {
        if i == 1 {
            continue;
        }
        let cells: Vec<&str> = line.trim().trim_matches('|').split('|').map(str::trim).collect();
        let tag = if i == 0 { "th" } else { "td" };
        s.push_str("<tr>");
        for c in cells {
            let _ = write!(s, "<{tag}>{}</{tag}>", esc(c));
        }
        s.push_str("</tr>");
    }
    s.push_str("</table><h2>Accuracy curves</h2><div>");
    let iou = accuracy(objects, 1.0, |o, x| o.iou.is_some_and(|v| v > x));
    let deg = accuracy(objects, 45.0, |o, x| o.rot_err_deg.is_some_and(|v| v < x));
    let cm = accuracy(objects, 10.0, |o, x| o.trans_err_cm.is_some_and(|v| v < x));
    s.push_str(&curve_svg(
        "3D IoU accuracy (IoU > x)",
        "IoU threshold",
        1.0,
        &[("all objects", "#3b6fd4", iou)],
    ));
    s.push_str(&curve_svg(
        "Rotation accuracy (Deg < x)",
        "degrees",
        45.0,
        &[("all objects", "#c0392b", deg)],
    ));
    s.push_str(&curve_svg("Translation accuracy (Sht < x)", "cm", 10.0, &[("all objects", "#27ae60", cm)]));
    s.push_str("<p>Curves pool every evaluated object (missing predictions never pass); the table's numbers are per-category macro means.</p></div>");
    s.push_str("<h2>Per domain</h2>");
    s.push_str(&bars_svg("domain", &metrics.per_domain));
    s.push_str("<h2>Per category</h2>");
    s.push_str(&bars_svg("category", &metrics.per_category));
    if let Some(b) = &metrics.bootstrap {
        let _ = write!(
            s,
            "<p>Intervals: 95 % percentile bootstrap over {}s (stratified by {}), {} resamples, seed {}.</p>",
            esc(&b.unit),
            esc(&b.strata),
            b.resamples,
            b.seed
        );
    }
    s.push_str("<h2>Grasp success against pose error</h2>");
    if let Some(g) = &metrics.grasp {
        let _ = write!(
            s,
            "<p>Grasps planned from the prediction, executed in the true scene. {}</p><div>",
            esc(grasp_line(g).trim())
        );
        s.push_str(&grasp_bins_svg(
            "Every tier, by rotation error (bars: lifted)",
            "rotation error (degrees)",
            &g.by_rot_err_deg,
            true,
        ));
        s.push_str(&grasp_bins_svg(
            "Every tier, by translation error (bars: lifted)",
            "translation error (cm)",
            &g.by_trans_err_cm,
            true,
        ));
        s.push_str("</div>");
        for (name, x) in g.per_gripper.iter().filter(|_| g.per_gripper.len() > 1) {
            let _ = write!(s, "<h3>Gripper {} ({} trials)</h3><div>", esc(name), x.n_trials);
            s.push_str(&grasp_bins_svg(
                &format!("{name}: every tier, by rotation error"),
                "rotation error (degrees)",
                &x.by_rot_err_deg,
                true,
            ));
            s.push_str(&grasp_bins_svg(
                &format!("{name}: every tier, by translation error"),
                "translation error (cm)",
                &x.by_trans_err_cm,
                true,
            ));
            s.push_str("</div>");
        }
    } else {
        s.push_str("<p>Grasp simulation has not run for this report (no grasp section in metrics.json; run with <code>--grasp</code>).</p>");
    }
    if let Some(a) = &metrics.articulated {
        s.push_str("<h2>Articulated tasks against the part's pose error</h2>");
        let _ = write!(
            s,
            "<p>Planned from the predicted pose of the drawer front or door, executed in the true scene against its joint. {}</p>",
            esc(articulated_line(a).trim())
        );
        for (name, t) in &a.tasks {
            let as_bins = |bins: &[crate::report::metrics::TaskBin]| -> Vec<GraspBin> {
                bins.iter()
                    .map(|b| GraspBin {
                        from: b.from,
                        to: b.to,
                        n_trials: b.n_trials,
                        lifted: b.n_success,
                        rate: b.rate,
                        ci95: b.ci95,
                        tiers: Default::default(),
                    })
                    .collect()
            };
            let _ = write!(s, "<h3>{} ({} trials)</h3><div>", esc(name), t.n_trials);
            s.push_str(&grasp_bins_svg(
                &format!("{name}: success by rotation error"),
                "rotation error (degrees)",
                &as_bins(&t.by_rot_err_deg),
                false,
            ));
            s.push_str(&grasp_bins_svg(
                &format!("{name}: success by translation error"),
                "translation error (cm)",
                &as_bins(&t.by_trans_err_cm),
                false,
            ));
            s.push_str("</div>");
        }
    }
    if let Some(st) = &metrics.stability {
        s.push_str(&stability_html(st, objects));
    }
    if history.len() >= 2 {
        let n = history.len() as f64;
        let pts = |key: &str| {
            history
                .iter()
                .enumerate()
                .map(|(i, h)| (i as f64, h[key].as_f64().unwrap_or(0.0)))
                .collect::<Vec<_>>()
        };
        s.push_str("<h2>Trend of recorded runs</h2>");
        s.push_str(&curve_svg(
            "history (oldest → newest)",
            "recorded run",
            n - 1.0,
            &[("AUC@50", "#3b6fd4", pts("AUC_IoU50")), ("VUS@5°5cm", "#e8893a", pts("VUS_5d5cm"))],
        ));
    }
    s.push_str("<h2>Views</h2><p>RGB with ground truth in green and predictions in red; the depth the predictor saw; the instance mask.</p><div class=\"grid\">");
    for (scene, view, pngs) in thumbnails {
        s.push_str("<figure>");
        for (png, what) in pngs.iter().zip(["rgb", "depth", "mask"]) {
            let b64 = base64::engine::general_purpose::STANDARD.encode(png);
            let _ = write!(
                s,
                "<img alt=\"{} {} {what}\" src=\"data:image/png;base64,{b64}\">",
                esc(scene),
                esc(view)
            );
        }
        let _ = write!(s, "<figcaption>{} / {}</figcaption></figure>", esc(scene), esc(view));
    }
    s.push_str("</div></body></html>\n");
    s
}

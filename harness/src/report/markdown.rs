//! The run's Markdown: headline rows in the paper's column order (each number with its interval)
//! and the grasp section, shared by `report.md`, `report.html` and the printed table.

use crate::report::metrics::{
    ArticulatedSection, GraspBin, GraspSection, Headline, TIER_NAMES, TaskBin, TaskStats,
};
use crate::report::table::render;

/// Categories with fewer evaluated objects are flagged (†) in every table and chart.
pub const SMALL_N: u64 = 10;

/// A number, with its interval from `intervals_95` when there is one: `36.30 [33.10, 39.40]`.
fn cell(h: &Headline, key: &str, times_100: bool) -> String {
    let scale = if times_100 { 100.0 } else { 1.0 };
    let Some(x) = h.value(key) else { return "—".into() };
    match h.interval(key) {
        Some([lo, hi]) => format!("{:.2} [{:.2}, {:.2}]", x * scale, lo * scale, hi * scale),
        None => format!("{:.2}", x * scale),
    }
}

/// A headline row: the paper's columns, then time and counts.
pub fn row(label: &str, h: &Headline) -> Vec<String> {
    vec![
        label.to_owned(),
        cell(h, "AUC_IoU25", true),
        cell(h, "AUC_IoU50", true),
        cell(h, "AUC_IoU75", true),
        cell(h, "VUS_5d2cm", true),
        cell(h, "VUS_5d5cm", true),
        cell(h, "deg_mean", false),
        cell(h, "sht_mean", false),
        cell(h, "time_ms_per_object", false),
        format!("{}", h.n_objects),
        format!("{}", h.n_missing),
    ]
}

/// The header of [`row`].
pub fn header(first: &str) -> Vec<String> {
    [
        first,
        "AUC@25",
        "AUC@50",
        "AUC@75",
        "VUS@5°2cm",
        "VUS@5°5cm",
        "Deg",
        "Sht (cm)",
        "Time (ms)",
        "n",
        "missing",
    ]
    .map(String::from)
    .to_vec()
}

fn pct(v: Option<f64>) -> String {
    v.map_or("—".to_owned(), |x| format!("{:.1}", x * 100.0))
}

/// A number as JSON writes it (`5.0`, not `5`): the tables have always shown bin edges so.
fn json_number(x: f64) -> String {
    serde_json::Value::from(x).to_string()
}

/// One line: grasp success with its interval, the later tiers, and percent cleared.
pub fn grasp_line(g: &GraspSection) -> String {
    format!(
        "\nGrasp success (lifted) {} % [95 % CI {}, {}] over {} trials; held {} %; survived the tug {} %; transported {} %; placed upright {} % ({} % of those transported); {} ungraspable objects listed; percent cleared {}.\n",
        pct(Some(g.success_rate)),
        pct(Some(g.success_rate_ci95[0])),
        pct(Some(g.success_rate_ci95[1])),
        g.n_trials,
        pct(Some(g.tiers.held.rate)),
        pct(Some(g.tiers.survived_tug.rate)),
        pct(Some(g.tiers.transported.rate)),
        pct(Some(g.tiers.placed_upright.rate)),
        pct(Some(g.placed_given_transported.rate)),
        g.ungraspable.len(),
        g.percent_cleared
            .map_or("— (clutter rounds off: --grasp-clutter)".to_owned(), |x| format!("{x:.1} %")),
    )
}

/// One line: each articulated task's success with its interval.
pub fn articulated_line(a: &ArticulatedSection) -> String {
    let parts: Vec<String> = a
        .tasks
        .iter()
        .map(|(name, t)| {
            format!(
                "{name} {}/{} = {} % [95 % CI {}, {}]",
                t.n_success,
                t.n_trials,
                pct(Some(t.rate)),
                pct(Some(t.ci95[0])),
                pct(Some(t.ci95[1]))
            )
        })
        .collect();
    format!("\nArticulated tasks: {}.\n", parts.join("; "))
}

/// The report's articulated-task section: each task's success, failures, and success against the
/// part's pose error.
pub fn articulated_markdown(a: &ArticulatedSection) -> String {
    let mut s = String::from("\n## Articulated tasks\n");
    s.push_str(&articulated_line(a));
    let mut rows = vec![
        ["task", "trials", "successes", "rate (%)", "95 % CI (%)", "not applicable", "failures"]
            .map(String::from)
            .to_vec(),
    ];
    for (name, t) in &a.tasks {
        let failures: Vec<String> = t.failures.iter().map(|(k, v)| format!("{k} {v}")).collect();
        rows.push(vec![
            name.clone(),
            t.n_trials.to_string(),
            t.n_success.to_string(),
            pct(Some(t.rate)),
            format!("{}–{}", pct(Some(t.ci95[0])), pct(Some(t.ci95[1]))),
            t.not_applicable.to_string(),
            if failures.is_empty() { "—".into() } else { failures.join(", ") },
        ]);
    }
    s.push('\n');
    s.push_str(&render(&rows));
    for (what, pick) in [
        ("rotation error (°)", (|t: &TaskStats| &t.by_rot_err_deg) as fn(&TaskStats) -> &Vec<TaskBin>),
        ("translation error (cm)", |t: &TaskStats| &t.by_trans_err_cm),
    ] {
        let mut rows = vec![vec![format!("part's {what}")]];
        rows[0].extend(a.tasks.keys().map(|k| format!("{k}: n, rate (%)")));
        let Some(first) = a.tasks.values().next() else { continue };
        for (i, edge) in pick(first).iter().enumerate() {
            let mut row = vec![match edge.to {
                Some(to) => format!("{}–{to}", json_number(edge.from)),
                None => format!("≥ {}", json_number(edge.from)),
            }];
            for t in a.tasks.values() {
                let b = &pick(t)[i];
                row.push(format!("{}, {}", b.n_trials, pct(b.rate)));
            }
            rows.push(row);
        }
        s.push('\n');
        s.push_str(&render(&rows));
    }
    s
}

/// A bin's range as the tables write it.
pub fn bin_range(b: &GraspBin) -> String {
    match b.to {
        Some(to) => format!("{}–{to}", json_number(b.from)),
        None => format!("≥ {}", json_number(b.from)),
    }
}

/// The report's grasp section: tiers, each gripper, success of every tier against pose error,
/// failures, ungraspable objects.
pub fn grasp_markdown(g: &GraspSection) -> String {
    let mut s = String::from("\n## Grasps\n");
    s.push_str(&grasp_line(g));
    let mut rows = vec![["tier", "successes", "rate (%)", "95 % CI (%)"].map(String::from).to_vec()];
    for (t, x) in g.tiers.named() {
        rows.push(vec![
            t.to_owned(),
            format!("{}", x.n_success),
            pct(Some(x.rate)),
            format!("{}–{}", pct(Some(x.ci95[0])), pct(Some(x.ci95[1]))),
        ]);
    }
    s.push('\n');
    s.push_str(&render(&rows));
    if !g.per_gripper.is_empty() {
        let mut rows = vec![["gripper", "trials"].map(String::from).to_vec()];
        rows[0].extend(TIER_NAMES.iter().map(|t| format!("{t} (%)")));
        for (name, x) in &g.per_gripper {
            let mut row = vec![name.clone(), format!("{}", x.n_trials)];
            row.extend(x.tiers.named().iter().map(|(_, t)| pct(Some(t.rate))));
            rows.push(row);
        }
        s.push('\n');
        s.push_str(&render(&rows));
    }
    for (bins, unit) in
        [(&g.by_rot_err_deg, "rotation error (°)"), (&g.by_trans_err_cm, "translation error (cm)")]
    {
        let mut rows = vec![vec![unit.to_owned(), "trials".into()]];
        rows[0].extend(TIER_NAMES.iter().map(|t| format!("{t} (%)")));
        for b in bins {
            let mut row = vec![bin_range(b), format!("{}", b.n_trials)];
            row.extend(TIER_NAMES.iter().map(|t| {
                pct(b.tiers.get(*t).filter(|_| b.n_trials > 0).map(|x| x.rate).or(if *t == "lifted" {
                    b.rate
                } else {
                    None
                }))
            }));
            rows.push(row);
        }
        s.push('\n');
        s.push_str(&render(&rows));
    }
    if !g.failures.is_empty() {
        s.push_str("\nFailed trials: ");
        s.push_str(&g.failures.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", "));
        s.push_str(".\n");
    }
    let u = &g.ungraspable;
    if !u.is_empty() {
        s.push_str(&format!(
            "\n{} objects no grasp of the run's grippers can take (not counted as trials):\n",
            u.len()
        ));
        for x in u.iter().take(30) {
            s.push_str(&format!(
                "- `{}` / instance {} ({}): {}\n",
                x.scene_id, x.instance_id, x.category, x.reason
            ));
        }
        if u.len() > 30 {
            s.push_str(&format!("- … and {} more (metrics.json lists them all)\n", u.len() - 30));
        }
    }
    s
}

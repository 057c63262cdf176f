//! The run's Markdown: headline rows in the paper's column order (each number with its interval)
//! and the grasp section, shared by `report.md`, `report.html` and the printed table.

use crate::report::table::render;
use serde_json::Value;

/// Categories with fewer evaluated objects are flagged (†) in every table and chart.
pub const SMALL_N: u64 = 10;

/// A number, with its interval from `intervals_95` when there is one: `36.30 [33.10, 39.40]`.
fn cell(v: &Value, key: &str, times_100: bool) -> String {
    let scale = if times_100 { 100.0 } else { 1.0 };
    let Some(x) = v[key].as_f64() else { return "—".into() };
    let iv = &v["intervals_95"][key];
    match (iv[0].as_f64(), iv[1].as_f64()) {
        (Some(lo), Some(hi)) => format!("{:.2} [{:.2}, {:.2}]", x * scale, lo * scale, hi * scale),
        _ => format!("{:.2}", x * scale),
    }
}

/// A headline row: the paper's columns, then time and counts.
pub fn row(label: &str, s: &Value) -> Vec<String> {
    vec![
        label.to_owned(),
        cell(s, "AUC_IoU25", true),
        cell(s, "AUC_IoU50", true),
        cell(s, "AUC_IoU75", true),
        cell(s, "VUS_5d2cm", true),
        cell(s, "VUS_5d5cm", true),
        cell(s, "deg_mean", false),
        cell(s, "sht_mean", false),
        cell(s, "time_ms_per_object", false),
        format!("{}", s["n_objects"].as_u64().unwrap_or(0)),
        format!("{}", s["n_missing"].as_u64().unwrap_or(0)),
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

fn pct(v: &Value) -> String {
    v.as_f64().map_or("—".to_owned(), |x| format!("{:.1}", x * 100.0))
}

/// One line: grasp success with its interval, and percent cleared.
pub fn grasp_line(g: &Value) -> String {
    format!(
        "\nGrasp success (lifted) {} % [95 % CI {}, {}] over {} trials; held {} %; survived the tug {} %; {} ungraspable objects listed; percent cleared {}.\n",
        pct(&g["success_rate"]),
        pct(&g["success_rate_ci95"][0]),
        pct(&g["success_rate_ci95"][1]),
        g["n_trials"],
        pct(&g["tiers"]["held"]["rate"]),
        pct(&g["tiers"]["survived_tug"]["rate"]),
        g["ungraspable"].as_array().map_or(0, Vec::len),
        g["percent_cleared"]
            .as_f64()
            .map_or("— (clutter rounds off: --grasp-clutter)".to_owned(), |x| format!("{x:.1} %")),
    )
}

/// The report's grasp section: tiers, success against pose error, failures, ungraspable objects.
pub fn grasp_markdown(g: &Value) -> String {
    let mut s = String::from("\n## Grasps\n");
    s.push_str(&grasp_line(g));
    let mut rows = vec![["tier", "successes", "rate (%)", "95 % CI (%)"].map(String::from).to_vec()];
    for t in ["lifted", "held", "survived_tug"] {
        let x = &g["tiers"][t];
        rows.push(vec![
            t.to_owned(),
            format!("{}", x["n_success"]),
            pct(&x["rate"]),
            format!("{}–{}", pct(&x["ci95"][0]), pct(&x["ci95"][1])),
        ]);
    }
    s.push('\n');
    s.push_str(&render(&rows));
    for (key, unit) in
        [("by_rot_err_deg", "rotation error (°)"), ("by_trans_err_cm", "translation error (cm)")]
    {
        let mut rows = vec![vec![unit.to_owned(), "trials".into(), "lifted".into(), "rate (%)".into()]];
        for b in g[key].as_array().into_iter().flatten() {
            let range = match b["to"].as_f64() {
                Some(to) => format!("{}–{to}", b["from"]),
                None => format!("≥ {}", b["from"]),
            };
            rows.push(vec![range, format!("{}", b["n_trials"]), format!("{}", b["lifted"]), pct(&b["rate"])]);
        }
        s.push('\n');
        s.push_str(&render(&rows));
    }
    if let Some(f) = g["failures"].as_object().filter(|f| !f.is_empty()) {
        s.push_str("\nFailed trials: ");
        s.push_str(&f.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", "));
        s.push_str(".\n");
    }
    if let Some(u) = g["ungraspable"].as_array().filter(|u| !u.is_empty()) {
        s.push_str(&format!(
            "\n{} objects no grasp of this gripper can take (not counted as trials):\n",
            u.len()
        ));
        for x in u.iter().take(30) {
            s.push_str(&format!(
                "- `{}` / instance {} ({}): {}\n",
                x["scene_id"].as_str().unwrap_or(""),
                x["instance_id"],
                x["category"].as_str().unwrap_or(""),
                x["reason"].as_str().unwrap_or("")
            ));
        }
        if u.len() > 30 {
            s.push_str(&format!("- … and {} more (metrics.json lists them all)\n", u.len() - 30));
        }
    }
    s
}

//! The headline table, in the OMNI-PoseX paper's column order: AUC@25, AUC@50, AUC@75, VUS@5°2cm,
//! VUS@5°5cm (×100), Deg (°), Sht (cm).

use posebench_metrics::Summary;

/// Formats a value ×100 (fractions) or as is, `—` when undefined.
fn cell(v: Option<f64>, times_100: bool) -> String {
    match v {
        Some(x) if times_100 => format!("{:.2}", x * 100.0),
        Some(x) => format!("{x:.2}"),
        None => "—".to_owned(),
    }
}

/// A Markdown table with a header and one row per `(label, summary)`.
pub fn headline_table(rows: &[(String, &Summary)]) -> String {
    let header = ["", "AUC@25", "AUC@50", "AUC@75", "VUS@5°2cm", "VUS@5°5cm", "Deg", "Sht"];
    let mut lines: Vec<Vec<String>> = vec![header.iter().map(|s| s.to_string()).collect()];
    for (label, s) in rows {
        lines.push(vec![
            label.clone(),
            cell(s.AUC_IoU25, true),
            cell(s.AUC_IoU50, true),
            cell(s.AUC_IoU75, true),
            cell(s.VUS_5d2cm, true),
            cell(s.VUS_5d5cm, true),
            cell(s.deg_mean, false),
            cell(s.sht_mean, false),
        ]);
    }
    render(&lines)
}

/// Renders rows as an aligned Markdown table (first row is the header).
pub fn render(lines: &[Vec<String>]) -> String {
    let cols = lines.iter().map(Vec::len).max().unwrap_or(0);
    let width =
        |c: usize| lines.iter().filter_map(|l| l.get(c)).map(|s| s.chars().count()).max().unwrap_or(0);
    let widths: Vec<usize> = (0..cols).map(width).collect();
    let mut out = String::new();
    for (i, l) in lines.iter().enumerate() {
        out.push('|');
        for (c, w) in widths.iter().enumerate() {
            let s = l.get(c).map(String::as_str).unwrap_or("");
            let pad = w - s.chars().count();
            if c == 0 {
                out.push_str(&format!(" {s}{} |", " ".repeat(pad)));
            } else {
                out.push_str(&format!(" {}{s} |", " ".repeat(pad)));
            }
        }
        out.push('\n');
        if i == 0 {
            out.push('|');
            for (c, w) in widths.iter().enumerate() {
                let dashes = "-".repeat(w + 1);
                if c == 0 {
                    out.push_str(&format!(":{dashes}|"));
                } else {
                    out.push_str(&format!("{dashes}:|"));
                }
            }
            out.push('\n');
        }
    }
    out
}

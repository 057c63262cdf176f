//! `metrics.json`'s `stability` section for sequence suites: the per-object stability numbers
//! (`posebench_metrics::stability`) as macro means over categories — for the run, per domain and
//! per category — each with a 95 % percentile bootstrap interval (scenes resampled within domains;
//! objects when a domain has one scene), the object whose errors the report plots, and the
//! section's Markdown.

use crate::report::table::render;
use crate::run::result::{ObjectResult, StabilityRow};
use posebench_core::Domain;
use posebench_metrics::bootstrap::BootstrapOptions;
use posebench_metrics::stability::{
    FLIP_DEG, STABILITY_KEYS, StabilityRecord, class_stability_intervals, macro_stability,
    stability_intervals,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The `stability` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StabilitySection {
    /// Every tracked object (macro mean over categories).
    pub summary: StabilityNumbers,
    /// Per domain, by name.
    pub per_domain: BTreeMap<String, StabilityNumbers>,
    /// Per category, by name.
    pub per_category: BTreeMap<String, StabilityNumbers>,
    /// A rotation residual above this many degrees is a flip.
    pub flip_threshold_deg: f64,
    /// The object whose per-frame errors `report.html` plots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plotted: Option<PlottedObject>,
}

/// The stability numbers of a set of objects.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StabilityNumbers {
    /// [`STABILITY_KEYS`] → the macro mean (`null` when undefined).
    #[serde(flatten)]
    pub values: BTreeMap<String, Option<f64>>,
    /// Tracked objects.
    pub n_objects: usize,
    /// Their pairs of consecutive frames.
    pub n_pairs: usize,
    /// [`STABILITY_KEYS`] → `[lo, hi]` when a bootstrap ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intervals_95: Option<BTreeMap<String, Option<[f64; 2]>>>,
}

impl StabilityNumbers {
    /// A number by key.
    pub fn value(&self, key: &str) -> Option<f64> {
        self.values.get(key).copied().flatten()
    }

    /// Its interval.
    pub fn interval(&self, key: &str) -> Option<[f64; 2]> {
        self.intervals_95.as_ref().and_then(|iv| iv.get(key).copied().flatten())
    }
}

/// Which object's errors are plotted: among those estimated in the most frames, the one of median
/// rotation jitter (ties by scene and instance).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlottedObject {
    /// Scene index in the suite.
    pub scene_index: u64,
    /// Scene.
    pub scene_id: String,
    /// Instance.
    pub instance_id: u32,
    /// Category.
    pub category: String,
}

/// The bootstrap's clusters of stability rows: scenes when every domain has two, else objects (as
/// the headline's bootstrap), numbered in order of first appearance, each with its stratum (its
/// domain). One numbering may serve several runs' rows (a paired comparison).
pub(crate) struct Clusters {
    by_scene: bool,
    domains: Vec<Domain>,
    index: BTreeMap<(u64, u32), usize>,
    /// Each cluster's stratum.
    pub(crate) stratum: Vec<usize>,
}

impl Clusters {
    /// The clustering rule and strata for `rows` (every run that will be numbered by it).
    pub(crate) fn of<'a>(rows: impl Iterator<Item = &'a StabilityRow>) -> Self {
        let mut scenes_of: BTreeMap<Domain, std::collections::BTreeSet<u64>> = BTreeMap::new();
        for r in rows {
            scenes_of.entry(r.domain).or_default().insert(r.scene_index);
        }
        Clusters {
            by_scene: scenes_of.values().all(|s| s.len() >= 2),
            domains: scenes_of.keys().copied().collect(),
            index: BTreeMap::new(),
            stratum: Vec::new(),
        }
    }

    /// The rows as records, each with its cluster (numbered on first sight).
    pub(crate) fn records<'a>(
        &mut self,
        rows: impl Iterator<Item = &'a StabilityRow>,
    ) -> Vec<StabilityRecord<String>> {
        rows.map(|r| {
            let key = (r.scene_index, if self.by_scene { 0 } else { r.instance_id });
            let next = self.index.len();
            let cluster = *self.index.entry(key).or_insert_with(|| {
                self.stratum.push(self.domains.iter().position(|d| *d == r.domain).unwrap_or(0));
                next
            });
            StabilityRecord { class: r.category.clone(), cluster, values: r.stability.values() }
        })
        .collect()
    }
}

/// The records of `rows` with their clusters, and each cluster's stratum.
fn clustered(rows: &[&StabilityRow]) -> (Vec<StabilityRecord<String>>, Vec<usize>) {
    let mut c = Clusters::of(rows.iter().copied());
    let records = c.records(rows.iter().copied());
    (records, c.stratum)
}

/// The numbers of `rows`, with intervals from `bootstrap` resamples (0: none).
fn numbers(rows: &[&StabilityRow], bootstrap: usize) -> StabilityNumbers {
    let (records, stratum) = clustered(rows);
    let m = macro_stability(&records);
    let intervals = (bootstrap > 0 && !records.is_empty()).then(|| {
        let b = BootstrapOptions { resamples: bootstrap, ..BootstrapOptions::default() };
        let iv = stability_intervals(&records, &stratum, &b);
        STABILITY_KEYS.iter().zip(iv).map(|(k, v)| ((*k).to_owned(), v)).collect()
    });
    StabilityNumbers {
        values: STABILITY_KEYS
            .iter()
            .zip(m)
            .map(|(k, v)| ((*k).to_owned(), v.is_finite().then_some(v)))
            .collect(),
        n_objects: rows.len(),
        n_pairs: rows.iter().map(|r| r.stability.pairs).sum(),
        intervals_95: intervals,
    }
}

/// The section of a run's stability rows (`None` when there are none: not a sequence suite).
pub fn stability_section(rows: &[StabilityRow], bootstrap: usize) -> Option<StabilitySection> {
    if rows.is_empty() {
        return None;
    }
    let all: Vec<&StabilityRow> = rows.iter().collect();
    let mut per_domain = BTreeMap::new();
    for d in Domain::ALL {
        let rs: Vec<&StabilityRow> = rows.iter().filter(|r| r.domain == d).collect();
        if !rs.is_empty() {
            per_domain.insert(d.to_string(), numbers(&rs, bootstrap));
        }
    }
    // A category's intervals resample the run's scenes (as the headline's per-category ones do):
    // a category seen in one scene per domain would otherwise have none to resample.
    let (records, stratum) = clustered(&all);
    let b = BootstrapOptions { resamples: bootstrap, ..BootstrapOptions::default() };
    let by_class = (bootstrap > 0).then(|| class_stability_intervals(&records, &stratum, &b));
    let mut per_category = BTreeMap::new();
    let cats: std::collections::BTreeSet<&str> = rows.iter().map(|r| r.category.as_str()).collect();
    for c in cats {
        let rs: Vec<&StabilityRow> = rows.iter().filter(|r| r.category == c).collect();
        let mut n = numbers(&rs, 0);
        n.intervals_95 = by_class
            .as_ref()
            .and_then(|m| m.get(c))
            .map(|iv| STABILITY_KEYS.iter().zip(iv).map(|(k, v)| ((*k).to_owned(), *v)).collect());
        per_category.insert(c.to_owned(), n);
    }
    let most = rows.iter().map(|r| r.frames_estimated).max().unwrap_or(0);
    let mut longest: Vec<&StabilityRow> = rows.iter().filter(|r| r.frames_estimated == most).collect();
    longest.sort_by(|a, b| {
        a.stability
            .rot_jitter_rms_deg
            .total_cmp(&b.stability.rot_jitter_rms_deg)
            .then((a.scene_index, a.instance_id).cmp(&(b.scene_index, b.instance_id)))
    });
    let plotted = longest.get(longest.len() / 2).map(|r| PlottedObject {
        scene_index: r.scene_index,
        scene_id: r.scene_id.clone(),
        instance_id: r.instance_id,
        category: r.category.clone(),
    });
    Some(StabilitySection {
        summary: numbers(&all, bootstrap),
        per_domain,
        per_category,
        flip_threshold_deg: FLIP_DEG,
        plotted,
    })
}

/// The plotted object's per-frame errors: `(frame, rotation error °, translation error cm)` of the
/// frames in which it was evaluated (errors `None` where its prediction was missing).
pub fn plotted_series(p: &PlottedObject, objects: &[ObjectResult]) -> Vec<(usize, Option<f64>, Option<f64>)> {
    objects
        .iter()
        .filter(|o| o.scene_index == p.scene_index && o.instance_id == p.instance_id)
        .map(|o| (o.view_index, o.rot_err_deg, o.trans_err_cm))
        .collect()
}

/// A number with its interval: `1.23 [1.01, 1.50]`.
fn cell(n: &StabilityNumbers, key: &str) -> String {
    let Some(x) = n.value(key) else { return "—".into() };
    match n.interval(key) {
        Some([lo, hi]) => format!("{x:.2} [{lo:.2}, {hi:.2}]"),
        None => format!("{x:.2}"),
    }
}

/// The table's header.
pub fn stability_header(first: &str) -> Vec<String> {
    [
        first,
        "rot RMS (°)",
        "rot p95 (°)",
        "trans RMS (mm)",
        "trans p95 (mm)",
        "size RMS (%)",
        "flips (%)",
        "objects",
        "pairs",
    ]
    .map(String::from)
    .to_vec()
}

/// One row of the table.
pub fn stability_row(label: &str, n: &StabilityNumbers) -> Vec<String> {
    let mut row = vec![label.to_owned()];
    row.extend(STABILITY_KEYS.iter().map(|k| cell(n, k)));
    row.push(n.n_objects.to_string());
    row.push(n.n_pairs.to_string());
    row
}

/// One line for the printed table.
pub fn stability_line(s: &StabilitySection) -> String {
    let v = |k: &str| s.summary.value(k).map_or("—".to_owned(), |x| format!("{x:.2}"));
    format!(
        "\nStability over {} objects: rotation jitter RMS {} ° (p95 {}), translation jitter RMS {} mm (p95 {}), size jitter {} %, flips {} %.\n",
        s.summary.n_objects,
        v("rot_jitter_rms_deg"),
        v("rot_jitter_p95_deg"),
        v("trans_jitter_rms_mm"),
        v("trans_jitter_p95_mm"),
        v("size_jitter_rms_pct"),
        v("flip_rate_pct"),
    )
}

/// The report's stability section: the run, per domain, per category.
pub fn stability_markdown(s: &StabilitySection, sequence: &str) -> String {
    let mut out = format!(
        "\n## Temporal stability\n\nSequence: {sequence}. Residual between each estimated frame-to-frame change and the true one, modulo the object's symmetry (`docs/stability.md`); a flip is a rotation residual above {}°. Macro means over categories of per-object numbers.\n\n",
        s.flip_threshold_deg
    );
    let mut rows = vec![stability_header(""), stability_row("all (macro mean over categories)", &s.summary)];
    for (d, n) in &s.per_domain {
        rows.push(stability_row(d, n));
    }
    out.push_str(&render(&rows));
    out.push('\n');
    let mut rows = vec![stability_header("category")];
    for (c, n) in &s.per_category {
        rows.push(stability_row(c, n));
    }
    out.push_str(&render(&rows));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use posebench_metrics::stability::ObjectStability;

    fn row(scene: u64, domain: Domain, id: u32, category: &str, rot: f64, frames: usize) -> StabilityRow {
        StabilityRow {
            scene_index: scene,
            scene_id: format!("s{scene}"),
            domain,
            instance_id: id,
            category: category.into(),
            symmetry: "none".into(),
            frames_estimated: frames,
            stability: ObjectStability {
                pairs: frames - 1,
                rot_jitter_rms_deg: rot,
                rot_jitter_p95_deg: 2.0 * rot,
                trans_jitter_rms_mm: 1.0,
                trans_jitter_p95_mm: 2.0,
                size_jitter_rms_pct: 0.5,
                flip_rate_pct: if rot > 20.0 { 100.0 } else { 0.0 },
            },
        }
    }

    #[test]
    fn the_section_is_a_macro_mean_with_intervals_and_plots_a_median_object() {
        assert!(stability_section(&[], 100).is_none());
        let rows = vec![
            row(0, Domain::Household, 1, "mug", 1.0, 10),
            row(0, Domain::Household, 2, "mug", 3.0, 10),
            row(1, Domain::Household, 1, "can", 30.0, 10),
            row(2, Domain::Logistics, 1, "can", 6.0, 4),
        ];
        let s = stability_section(&rows, 200).unwrap();
        // mug: 2; can: 18 → 10.
        assert_eq!(s.summary.value("rot_jitter_rms_deg"), Some(10.0));
        assert_eq!(s.summary.value("flip_rate_pct"), Some(25.0));
        assert_eq!((s.summary.n_objects, s.summary.n_pairs), (4, 30));
        assert!(s.summary.interval("rot_jitter_rms_deg").is_some());
        assert_eq!(s.per_domain["logistics"].value("rot_jitter_rms_deg"), Some(6.0));
        assert_eq!(s.per_category["mug"].value("rot_jitter_rms_deg"), Some(2.0));
        // Of the three seen in 10 frames (rot 1, 3, 30), the median.
        let p = s.plotted.unwrap();
        assert_eq!((p.scene_index, p.instance_id, p.category.as_str()), (0, 2, "mug"));
        let md = stability_markdown(&stability_section(&rows, 0).unwrap(), "12 frames");
        let all = md.lines().find(|l| l.starts_with("| all")).unwrap();
        assert!(all.contains(" 10.00 |") && all.contains(" 25.00 |"), "{md}");
        assert!(md.contains("Sequence: 12 frames.") && md.contains("| can "), "{md}");
    }
}

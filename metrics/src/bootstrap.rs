//! Cluster bootstrap intervals of the headline numbers.
//!
//! A benchmark's objects are not independent draws: objects of one scene share its layout, lighting
//! and cameras. So intervals resample whole clusters (scenes) with replacement and recompute the
//! numbers exactly as the point estimate is computed — per class, then the unweighted mean over the
//! classes present in the resample — and report percentile intervals. [`paired_differences`] resamples
//! the clusters of two runs of the same scenes together, so that what the scenes share cancels in a
//! difference.
//!
//! Seeded (a resample's draws come from `(seed, resample index)`), so the same records give
//! bitwise-identical intervals on every run.

use crate::aggregate::{Additive, AggregateOptions, ClassMetrics, InstanceRecord, MissingPolicy, aggregate};
use posebench_core::rng::Rng;
use std::collections::BTreeMap;

/// The numbers that get intervals, by their `metrics.json` key, as fractions (Deg in °, Sht in cm).
pub const HEADLINE: [&str; 12] = [
    "AUC_IoU25",
    "AUC_IoU50",
    "AUC_IoU75",
    "VUS_5d2cm",
    "VUS_5d5cm",
    "VUS_10d2cm",
    "VUS_10d5cm",
    "iou_mean",
    "deg_auc_0_5",
    "sht_auc_0_10cm",
    "deg_mean",
    "sht_mean",
];

/// The value of a [`HEADLINE`] key.
pub fn headline(m: &ClassMetrics, key: &str) -> f64 {
    match key {
        "AUC_IoU25" => m.iou_auc[0],
        "AUC_IoU50" => m.iou_auc[1],
        "AUC_IoU75" => m.iou_auc[2],
        "VUS_5d2cm" => m.vus[0],
        "VUS_5d5cm" => m.vus[1],
        "VUS_10d2cm" => m.vus[2],
        "VUS_10d5cm" => m.vus[3],
        "deg_auc_0_5" => m.deg_auc,
        "sht_auc_0_10cm" => m.sht_auc,
        "deg_mean" => m.deg_mean,
        "sht_mean" => m.sht_mean,
        "iou_mean" => m.iou_mean,
        _ => f64::NAN,
    }
}

/// Whether larger is better for a [`HEADLINE`] key (Deg and Sht are errors).
pub fn higher_is_better(key: &str) -> bool {
    !matches!(key, "deg_mean" | "sht_mean")
}

/// How to bootstrap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BootstrapOptions {
    /// Resamples. Default 1 000.
    pub resamples: usize,
    /// Seed. Default 20 261 217.
    pub seed: u64,
    /// Coverage of the interval. Default 0.95.
    pub level: f64,
}

impl Default for BootstrapOptions {
    fn default() -> Self {
        BootstrapOptions { resamples: 1000, seed: 20_261_217, level: 0.95 }
    }
}

/// A percentile interval per [`HEADLINE`] key (`None` where the number is undefined in too many
/// resamples: fewer than 90 % finite).
pub type Intervals = BTreeMap<&'static str, Option<[f64; 2]>>;

/// Sums of one class's instances: each headline term ([`Additive::of`]), the instance count and the
/// count of present instances.
type Sums = ([f64; 12], f64, f64);

/// A cluster's [`Sums`] per class (by class rank).
type ClusterStats = Vec<(usize, [f64; 12], f64, f64)>;

/// Per-cluster statistics of the records (classes replaced by their rank), and the class count.
fn cluster_stats<K: Ord + Clone>(
    records: &[InstanceRecord<K>],
    cluster: &[usize],
    n_clusters: usize,
    classes: &BTreeMap<K, usize>,
    missing: MissingPolicy,
) -> Vec<ClusterStats> {
    let additive = Additive::new();
    let mut acc: Vec<BTreeMap<usize, Sums>> = vec![BTreeMap::new(); n_clusters];
    for (r, &c) in records.iter().zip(cluster) {
        if r.errors.is_none() && missing == MissingPolicy::Drop {
            continue;
        }
        let terms = additive.of(r.errors.as_ref());
        let e = acc[c].entry(classes[&r.class]).or_insert(([0.0; 12], 0.0, 0.0));
        for (s, t) in e.0.iter_mut().zip(terms) {
            *s += t;
        }
        e.1 += 1.0;
        e.2 += if r.errors.is_some() { 1.0 } else { 0.0 };
    }
    acc.into_iter().map(|m| m.into_iter().map(|(k, (t, n, p))| (k, t, n, p)).collect()).collect()
}

/// The class ranks of the records' classes.
fn class_ranks<'a, K: Ord + Clone + 'a>(
    records: impl Iterator<Item = &'a InstanceRecord<K>>,
) -> BTreeMap<K, usize> {
    let mut ks: Vec<K> = records.map(|r| r.class.clone()).collect();
    ks.sort();
    ks.dedup();
    ks.into_iter().enumerate().map(|(i, k)| (k, i)).collect()
}

/// Per-class totals of the picked clusters (each pick counted once more).
fn totals(stats: &[ClusterStats], picks: &[usize], n_classes: usize) -> Vec<Sums> {
    let mut t = vec![([0.0; 12], 0.0, 0.0); n_classes];
    for &c in picks {
        for (k, terms, n, p) in &stats[c] {
            let e = &mut t[*k];
            for (s, x) in e.0.iter_mut().zip(terms) {
                *s += x;
            }
            e.1 += n;
            e.2 += p;
        }
    }
    t
}

/// A class's headline numbers from its totals (NaN where undefined; `None` for an absent class).
fn class_values(t: &Sums) -> Option<[f64; 12]> {
    let (terms, n, p) = t;
    if *n == 0.0 {
        return None;
    }
    let mut v = [0.0; 12];
    for k in 0..12 {
        v[k] = if k >= 10 { if *p > 0.0 { terms[k] / p } else { f64::NAN } } else { terms[k] / n };
    }
    Some(v)
}

/// The unweighted mean over the present classes of each headline number (NaN values left out), as
/// `aggregate`'s class means.
fn macro_means(t: &[Sums]) -> [f64; 12] {
    let mut sum = [0.0; 12];
    let mut cnt = [0usize; 12];
    for v in t.iter().filter_map(class_values) {
        for k in 0..12 {
            if !v[k].is_nan() {
                sum[k] += v[k];
                cnt[k] += 1;
            }
        }
    }
    let mut out = [f64::NAN; 12];
    for k in 0..12 {
        if cnt[k] > 0 {
            out[k] = sum[k] / cnt[k] as f64;
        }
    }
    out
}

/// The cluster indices of one resample: within each stratum, as many clusters as it has, drawn
/// with replacement (a suite fixes its scenes per domain, so the resample does too).
pub(crate) fn draw(strata: &[Vec<usize>], seed: u64, b: usize) -> Vec<Vec<usize>> {
    let mut rng = Rng::for_stage(seed, b as u64, "bootstrap");
    strata
        .iter()
        .map(|members| {
            let n = members.len();
            (0..n).map(|_| members[((rng.unit() * n as f64) as usize).min(n - 1)]).collect()
        })
        .collect()
}

/// The clusters of each stratum (`stratum[c]` is cluster `c`'s), in cluster order.
pub(crate) fn strata_of(stratum: &[usize]) -> Vec<Vec<usize>> {
    let n = stratum.iter().max().map_or(0, |m| m + 1);
    let mut out = vec![Vec::new(); n];
    for (c, &s) in stratum.iter().enumerate() {
        out[s].push(c);
    }
    out
}

/// Type-7 (linear) quantile of sorted values.
pub(crate) fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, frac) = (pos.floor() as usize, pos - pos.floor());
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + frac * (sorted[hi] - sorted[lo])
}

/// Percentile intervals of per-key samples (in [`HEADLINE`] order).
fn intervals_of(samples: &[Vec<f64>], resamples: usize, level: f64) -> Intervals {
    HEADLINE
        .iter()
        .zip(samples)
        .map(|(&k, v)| {
            let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
            if (v.len() as f64) < 0.9 * resamples as f64 || v.is_empty() {
                return (k, None);
            }
            v.sort_by(f64::total_cmp);
            let a = (1.0 - level) / 2.0;
            (k, Some([quantile(&v, a), quantile(&v, 1.0 - a)]))
        })
        .collect()
}

/// Intervals of a run's numbers: the macro means, each class, each stratum's macro means.
#[derive(Clone, Debug, PartialEq)]
pub struct BootstrapIntervals<K> {
    /// Of the macro means over classes.
    pub overall: Intervals,
    /// Of each class's numbers.
    pub per_class: BTreeMap<K, Intervals>,
    /// Of each stratum's macro means, by stratum index.
    pub per_stratum: Vec<Intervals>,
}

/// Percentile intervals under stratified cluster resampling. `cluster[i]` is record `i`'s cluster
/// and `stratum[c]` cluster `c`'s stratum (dense numberings from 0; one stratum: plain cluster
/// bootstrap). A stratum with one cluster contributes it unchanged. Each resample's numbers are
/// those `aggregate` gives on the resampled records, from per-cluster sums (see `Additive`).
pub fn bootstrap_intervals<K: Ord + Clone>(
    records: &[InstanceRecord<K>],
    cluster: &[usize],
    stratum: &[usize],
    options: &AggregateOptions<K>,
    b: &BootstrapOptions,
) -> BootstrapIntervals<K> {
    let classes = class_ranks(records.iter());
    let n_clusters = stratum.len().max(cluster.iter().max().map_or(0, |m| m + 1));
    let stats = cluster_stats(records, cluster, n_clusters, &classes, options.missing);
    let strata = strata_of(stratum);
    let nc = classes.len();
    let empty = || vec![Vec::with_capacity(b.resamples); HEADLINE.len()];
    let mut overall = empty();
    let mut per_class: Vec<Vec<Vec<f64>>> = (0..nc).map(|_| empty()).collect();
    let mut per_stratum: Vec<Vec<Vec<f64>>> = (0..strata.len()).map(|_| empty()).collect();
    for i in 0..b.resamples {
        let picks = draw(&strata, b.seed, i);
        let all: Vec<usize> = picks.concat();
        let t = totals(&stats, &all, nc);
        for (k, x) in macro_means(&t).into_iter().enumerate() {
            overall[k].push(x);
        }
        for (c, samples) in per_class.iter_mut().enumerate() {
            // A class absent from a resample has no value there (counted as undefined).
            let v = class_values(&t[c]).unwrap_or([f64::NAN; 12]);
            for (k, x) in v.into_iter().enumerate() {
                samples[k].push(x);
            }
        }
        if strata.len() > 1 {
            for (s, p) in picks.iter().enumerate() {
                for (k, x) in macro_means(&totals(&stats, p, nc)).into_iter().enumerate() {
                    per_stratum[s][k].push(x);
                }
            }
        }
    }
    let per_stratum = if strata.len() > 1 {
        per_stratum.iter().map(|s| intervals_of(s, b.resamples, b.level)).collect()
    } else {
        vec![intervals_of(&overall, b.resamples, b.level)]
    };
    BootstrapIntervals {
        overall: intervals_of(&overall, b.resamples, b.level),
        per_class: classes
            .into_keys()
            .zip(&per_class)
            .map(|(k, s)| (k, intervals_of(s, b.resamples, b.level)))
            .collect(),
        per_stratum,
    }
}

/// A paired difference `new − base` per [`HEADLINE`] key: the point difference and its percentile
/// interval when both runs' clusters are resampled together.
#[derive(Clone, Debug, PartialEq)]
pub struct PairedDifference {
    /// `new − base` on the full data.
    pub delta: f64,
    /// Its interval (`None` where undefined).
    pub interval: Option<[f64; 2]>,
}

/// Paired bootstrap of `new − base` (see [`PairedDifference`]): `base` and `new` hold the records
/// of the same clusters (`cluster` indices name the same scene in both; `stratum` as in
/// [`bootstrap_intervals`]). The point difference is `aggregate`'s on the full data.
pub fn paired_differences<K: Ord + Clone>(
    base: (&[InstanceRecord<K>], &[usize]),
    new: (&[InstanceRecord<K>], &[usize]),
    stratum: &[usize],
    options: &AggregateOptions<K>,
    b: &BootstrapOptions,
) -> BTreeMap<&'static str, PairedDifference> {
    let opts = AggregateOptions { missing: options.missing, gt_counts: None };
    let classes = class_ranks(base.0.iter().chain(new.0));
    let n_clusters = stratum.len().max(base.1.iter().chain(new.1).max().map_or(0, |m| m + 1));
    let sb = cluster_stats(base.0, base.1, n_clusters, &classes, options.missing);
    let sn = cluster_stats(new.0, new.1, n_clusters, &classes, options.missing);
    let strata = strata_of(stratum);
    let nc = classes.len();
    let mut samples = vec![Vec::with_capacity(b.resamples); HEADLINE.len()];
    for i in 0..b.resamples {
        let picks = draw(&strata, b.seed, i).concat();
        let (mb, mn) = (macro_means(&totals(&sb, &picks, nc)), macro_means(&totals(&sn, &picks, nc)));
        for k in 0..HEADLINE.len() {
            samples[k].push(mn[k] - mb[k]);
        }
    }
    let intervals = intervals_of(&samples, b.resamples, b.level);
    let (pb, pn) = (aggregate(base.0, &opts).class_means, aggregate(new.0, &opts).class_means);
    HEADLINE
        .iter()
        .map(|&k| {
            (k, PairedDifference { delta: headline(&pn, k) - headline(&pb, k), interval: intervals[k] })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aggregate::PoseErrors;

    /// `n_scenes` scenes of `per_scene` objects in 3 classes; a scene effect shifts every IoU of the
    /// scene (so objects of a scene are correlated), plus object noise. The true AUC is that of the
    /// generating distribution, estimated from a very large sample.
    fn synthetic(
        n_scenes: usize,
        per_scene: usize,
        seed: u64,
        shift: f64,
    ) -> (Vec<InstanceRecord<u8>>, Vec<usize>) {
        let mut rng = Rng::new(seed);
        let (mut recs, mut cl) = (Vec::new(), Vec::new());
        for s in 0..n_scenes {
            let scene = 0.1 * rng.gauss();
            for o in 0..per_scene {
                let iou = (0.5 + shift + scene + 0.2 * rng.gauss()).clamp(0.0, 1.0);
                let deg = (20.0 + 10.0 * rng.gauss()).abs();
                recs.push(InstanceRecord {
                    class: (o % 3) as u8,
                    errors: Some(PoseErrors { rot_err_deg: deg, trans_err_cm: 2.0 * rng.unit(), iou }),
                    detect_score: None,
                });
                cl.push(s);
            }
        }
        (recs, cl)
    }

    #[test]
    fn intervals_cover_the_true_value_at_about_the_nominal_rate() {
        let opts = AggregateOptions::default();
        let (big, _) = synthetic(5_000, 12, 1, 0.0);
        let truth = headline(&aggregate(&big, &opts).class_means, "AUC_IoU50");
        let b = BootstrapOptions { resamples: 200, ..Default::default() };
        let trials = 100;
        let mut covered = 0;
        for t in 0..trials {
            let (recs, cl) = synthetic(25, 12, 100 + t, 0.0);
            let one = vec![0; 25];
            let iv = bootstrap_intervals(&recs, &cl, &one, &opts, &b).overall["AUC_IoU50"].unwrap();
            covered += usize::from(iv[0] <= truth && truth <= iv[1]);
        }
        let rate = covered as f64 / trials as f64;
        // Percentile intervals from 25 clusters run slightly narrow; 100 trials have a binomial σ
        // of 2.2 points at 95 %.
        assert!((0.87..=0.99).contains(&rate), "coverage {rate:.3} of nominal 0.95");
    }

    #[test]
    fn a_run_against_itself_differs_by_exactly_zero() {
        let (recs, cl) = synthetic(20, 10, 5, 0.0);
        let strata = vec![0; 20];
        let d = paired_differences(
            (&recs, &cl),
            (&recs, &cl),
            &strata,
            &AggregateOptions::default(),
            &BootstrapOptions::default(),
        );
        for (k, x) in &d {
            assert_eq!(x.delta, 0.0, "{k}");
            assert_eq!(x.interval, Some([0.0, 0.0]), "{k}");
        }
    }

    #[test]
    fn a_real_difference_is_flagged_and_is_narrower_paired() {
        let opts = AggregateOptions::default();
        let b = BootstrapOptions::default();
        let (base, cl) = synthetic(20, 10, 7, 0.0);
        // The same scenes, every IoU 0.05 better.
        let better: Vec<InstanceRecord<u8>> = base
            .iter()
            .map(|r| {
                let mut r = r.clone();
                if let Some(e) = r.errors.as_mut() {
                    e.iou = (e.iou + 0.05).min(1.0);
                }
                r
            })
            .collect();
        let strata: Vec<usize> = (0..20).map(|s| s % 2).collect();
        let d = &paired_differences((&base, &cl), (&better, &cl), &strata, &opts, &b)["iou_mean"];
        let iv = d.interval.unwrap();
        assert!(d.delta > 0.03 && iv[0] > 0.0, "delta {} interval {iv:?}", d.delta);
        // Unpaired, the scene effect (σ 0.1) swamps a 0.05 shift.
        let ia = bootstrap_intervals(&base, &cl, &strata, &opts, &b).overall["iou_mean"].unwrap();
        assert!(ia[1] - ia[0] > 2.0 * (iv[1] - iv[0]), "unpaired {ia:?} vs paired {iv:?}");
    }

    #[test]
    fn per_cluster_sums_reproduce_the_aggregate_exactly() {
        for missing in [MissingPolicy::Fail, MissingPolicy::Drop] {
            let opts = AggregateOptions { missing, gt_counts: None };
            let (mut recs, cl) = synthetic(12, 9, 11, 0.0);
            for r in recs.iter_mut().step_by(7) {
                r.errors = None;
            }
            let classes = class_ranks(recs.iter());
            let stats = cluster_stats(&recs, &cl, 12, &classes, missing);
            let fast = macro_means(&totals(&stats, &(0..12).collect::<Vec<_>>(), classes.len()));
            let slow = aggregate(&recs, &opts).class_means;
            for (k, &key) in HEADLINE.iter().enumerate() {
                let (f, s) = (fast[k], headline(&slow, key));
                assert!((f - s).abs() <= 1e-12 * s.abs().max(1.0), "{key} ({missing:?}): {f} vs {s}");
            }
        }
    }

    #[test]
    fn intervals_are_seeded_and_bracket_the_point() {
        let opts = AggregateOptions::default();
        let (recs, cl) = synthetic(30, 8, 3, 0.0);
        let b = BootstrapOptions::default();
        let strata: Vec<usize> = (0..30).map(|s| s % 3).collect();
        let a = bootstrap_intervals(&recs, &cl, &strata, &opts, &b);
        assert_eq!(a, bootstrap_intervals(&recs, &cl, &strata, &opts, &b));
        let point = aggregate(&recs, &opts);
        for k in HEADLINE {
            let iv = a.overall[k].unwrap();
            let p = headline(&point.class_means, k);
            assert!(iv[0] <= p && p <= iv[1], "{k}: {p} outside {iv:?}");
            for (c, m) in &point.per_class {
                let iv = a.per_class[c][k].unwrap();
                let p = headline(m, k);
                assert!(iv[0] <= p && p <= iv[1], "class {c} {k}: {p} outside {iv:?}");
            }
        }
        assert_eq!(a.per_stratum.len(), 3);
    }
}

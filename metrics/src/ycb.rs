//! YCB-Video AUC of ADD / ADD-S (PoseCNN toolbox `VOCap`, spec §6).

/// The YCB-Video threshold: 10 cm.
pub const YCB_MAX_M: f64 = 0.1;

/// `VOCap` area under the accuracy–threshold curve of distances in metres, up to `max_m`, normalised to
/// [0, 1]. Distances above `max_m` (strictly) count in `n` but never pass. `None` when none is
/// ≤ `max_m`, where the original code fails.
pub fn vocap_auc(distances_m: &[f64], max_m: f64) -> Option<f64> {
    let n = distances_m.len();
    let mut finite: Vec<f64> = distances_m.iter().copied().filter(|&d| d <= max_m).collect();
    if finite.is_empty() {
        return None;
    }
    finite.sort_unstable_by(f64::total_cmp);
    let m = finite.len();
    // mrec = [0, d_1..d_m, max], mpre = [0, acc_1..acc_m, acc_m] with acc_k = k/n.
    let rec = |i: usize| match i {
        0 => 0.0,
        i if i <= m => finite[i - 1],
        _ => max_m,
    };
    let pre = |i: usize| match i {
        0 => 0.0,
        i => i.min(m) as f64 / n as f64,
    };
    let mut area = 0.0;
    for i in 1..=m + 1 {
        if rec(i) != rec(i - 1) {
            area += (rec(i) - rec(i - 1)) * pre(i);
        }
    }
    Some(area / max_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perfect_and_failed() {
        assert_eq!(vocap_auc(&[0.0, 0.0], YCB_MAX_M), Some(1.0));
        assert_eq!(vocap_auc(&[0.2, 0.3], YCB_MAX_M), None);
        // One at 5 cm of two: VOCap credits each interval with the upper step, so [0, 5 cm] counts
        // 1/2 as well as [5, 10 cm] (the exact area 0.25 plus d_m/(0.1·n) = 0.25).
        let auc = vocap_auc(&[0.05, 1.0], YCB_MAX_M).unwrap();
        assert!((auc - 0.5).abs() < 1e-15);
    }
}

//! Command-line values with their own syntax: `--oracle-noise` and `--shard`.

use posebench_predictor::oracle::OracleNoise;

/// Parses `--oracle-noise ROT_DEG,TRANS_M,SIZE_REL`.
pub fn parse_noise(s: &str) -> Result<OracleNoise, String> {
    let parts: Vec<&str> = s.split(',').collect();
    let nums: Result<Vec<f64>, _> = parts.iter().map(|p| p.trim().parse::<f64>()).collect();
    match nums.as_deref() {
        Ok([r, t, sz]) if [*r, *t, *sz].iter().all(|x| x.is_finite() && *x >= 0.0) => {
            Ok(OracleNoise { rot_sigma_deg: *r, trans_sigma_m: *t, size_sigma_rel: *sz })
        }
        _ => Err(format!(
            "--oracle-noise {s:?}: expected ROT_DEG,TRANS_M,SIZE_REL, three non-negative numbers"
        )),
    }
}

/// Parses `--shard I/N` (0 ≤ I < N).
pub fn parse_shard(s: &str) -> Result<(u64, u64), String> {
    let bad = || format!("--shard {s:?}: expected I/N with 0 <= I < N, e.g. 0/3");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (u64, u64) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

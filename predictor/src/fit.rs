//! Small geometric fits for the training-free baseline: robust trimming, a RANSAC support plane, a 2D
//! convex hull and the minimum-area enclosing rectangle (rotating calipers).

use nalgebra::{Matrix3, SymmetricEigen, Vector2, Vector3};
use posebench_core::rng::Rng;
use serde::{Deserialize, Serialize};

/// The upper median of a non-empty list (the element at index `len / 2` once sorted).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The coordinate-wise median of non-empty points.
pub fn median_point(points: &[Vector3<f64>]) -> Vector3<f64> {
    Vector3::new(
        median(points.iter().map(|p| p.x).collect()),
        median(points.iter().map(|p| p.y).collect()),
        median(points.iter().map(|p| p.z).collect()),
    )
}

/// Keeps points within `k` robust standard deviations (1.4826·MAD) of the median distance to the
/// median point (plus `floor_m`).
pub fn trim_outliers(points: &[Vector3<f64>], k: f64, floor_m: f64) -> Vec<Vector3<f64>> {
    if points.len() < 4 {
        return points.to_vec();
    }
    let center = median_point(points);
    let d: Vec<f64> = points.iter().map(|p| (p - center).norm()).collect();
    let md = median(d.clone());
    let mad = median(d.iter().map(|x| (x - md).abs()).collect());
    let limit = md + k * 1.4826 * mad + floor_m;
    points.iter().zip(&d).filter(|(_, x)| **x <= limit).map(|(p, _)| *p).collect()
}

/// A plane `n·x = offset` with unit normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Offset along the normal.
    pub offset: f64,
}

/// The scatter matrix of the points about `mean`: Σ (p − mean)(p − mean)ᵀ (the covariance times their
/// number; its eigenvectors are the principal axes).
pub fn scatter(points: &[Vector3<f64>], mean: &Vector3<f64>) -> Matrix3<f64> {
    let mut m = Matrix3::zeros();
    for p in points {
        let d = p - mean;
        m += d * d.transpose();
    }
    m
}

/// Which RANSAC candidate [`support_plane`] keeps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Support {
    /// The highest candidate holding at least a fifth of the points (the default): what an object
    /// rests on is the top level around it (a shelf board, a box lid), while a floor or lower shelf
    /// further down is often larger in view.
    #[default]
    Highest,
    /// The candidate with the most inliers (classic RANSAC), if it holds a fifth of the points.
    Largest,
}

/// The support plane under an object: RANSAC over the points around it, seeded.
///
/// With `max_tilt_deg <= 0` the support is horizontal (normal `up`, one sampled point fixes a
/// candidate); otherwise three points do and the normal may tilt up to `max_tilt_deg` from `up` (with
/// `refine_normal`, refit to the inliers by least squares). `rule` picks among the candidates
/// (inliers: points within `tol_m`); the offset is the inliers' mean. `None` when no candidate holds
/// a fifth of the points.
pub fn support_plane(
    points: &[Vector3<f64>],
    up: &Vector3<f64>,
    max_tilt_deg: f64,
    tol_m: f64,
    rule: Support,
    refine_normal: bool,
    seed: u64,
) -> Option<Plane> {
    if points.len() < 10 {
        return None;
    }
    let mut rng = Rng::for_stage(seed, 0, "ransac");
    let cos_tilt = max_tilt_deg.to_radians().cos();
    let inliers_of = |pl: Plane| points.iter().filter(move |p| (pl.normal.dot(p) - pl.offset).abs() < tol_m);
    let mut best: Option<(usize, Plane)> = None;
    for _ in 0..200 {
        let a = points[rng.below(points.len())];
        let normal = if max_tilt_deg <= 0.0 {
            *up
        } else {
            let (b, c) = (points[rng.below(points.len())], points[rng.below(points.len())]);
            let n = (b - a).cross(&(c - a));
            if n.norm() < 1e-9 {
                continue;
            }
            let n = n.normalize() * n.dot(up).signum();
            if n.dot(up) < cos_tilt {
                continue;
            }
            n
        };
        let candidate = Plane { normal, offset: normal.dot(&a) };
        let count = inliers_of(candidate).count();
        let better = best.as_ref().is_none_or(|(k, b)| match rule {
            Support::Highest => candidate.offset > b.offset,
            Support::Largest => count > *k,
        });
        if count * 5 >= points.len() && better {
            best = Some((count, candidate));
        }
    }
    let (_, plane) = best?;
    let inliers: Vec<Vector3<f64>> = inliers_of(plane).copied().collect();
    let mean = inliers.iter().sum::<Vector3<f64>>() / inliers.len() as f64;
    let mut normal = plane.normal;
    if max_tilt_deg > 0.0 && refine_normal {
        let eig = SymmetricEigen::new(scatter(&inliers, &mean));
        let n: Vector3<f64> = eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned();
        let n = n * n.dot(up).signum();
        if n.dot(up) >= cos_tilt {
            normal = n;
        }
    }
    Some(Plane { normal, offset: normal.dot(&mean) })
}

/// Convex hull of 2D points (Andrew's monotone chain), counter-clockwise.
pub fn convex_hull(points: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    let mut pts = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| (a - o).perp(&(b - o));
    let mut lower: Vec<Vector2<f64>> = Vec::new();
    for p in &pts {
        while lower.len() >= 2 && cross(&lower[lower.len() - 2], &lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(*p);
    }
    let mut upper: Vec<Vector2<f64>> = Vec::new();
    for p in pts.iter().rev() {
        while upper.len() >= 2 && cross(&upper[upper.len() - 2], &upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(*p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// A rectangle: centre, unit axis of the first side, and the two full side lengths.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Centre.
    pub center: Vector2<f64>,
    /// Unit direction of side `extent[0]`.
    pub axis: Vector2<f64>,
    /// Full side lengths along `axis` and its perpendicular.
    pub extent: [f64; 2],
}

/// The minimum-area rectangle enclosing the points: one side is collinear with a hull edge.
pub fn min_area_rect(points: &[Vector2<f64>]) -> Option<Rect> {
    let hull = convex_hull(points);
    if hull.len() < 3 {
        return None;
    }
    let mut best: Option<(f64, Rect)> = None;
    for i in 0..hull.len() {
        let e = hull[(i + 1) % hull.len()] - hull[i];
        if e.norm() < 1e-12 {
            continue;
        }
        let a = e.normalize();
        let b = Vector2::new(-a.y, a.x);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &hull {
            let (u, v) = (p.dot(&a), p.dot(&b));
            lo = [lo[0].min(u), lo[1].min(v)];
            hi = [hi[0].max(u), hi[1].max(v)];
        }
        let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
        if best.as_ref().is_none_or(|(x, _)| area < *x) {
            let center = a * (lo[0] + hi[0]) / 2.0 + b * (lo[1] + hi[1]) / 2.0;
            best = Some((area, Rect { center, axis: a, extent: [hi[0] - lo[0], hi[1] - lo[1]] }));
        }
    }
    best.map(|(_, r)| r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_area_rect_of_a_rotated_rectangle() {
        let (a, s, c) = (0.4f64, 0.4f64.sin(), 0.4f64.cos());
        let _ = a;
        let mut pts = Vec::new();
        for i in 0..=10 {
            for j in 0..=4 {
                let (x, y) = (i as f64 * 0.03 - 0.15, j as f64 * 0.025 - 0.05);
                pts.push(Vector2::new(c * x - s * y + 1.0, s * x + c * y - 2.0));
            }
        }
        let r = min_area_rect(&pts).unwrap();
        let mut ext = r.extent;
        ext.sort_by(f64::total_cmp);
        assert!((ext[0] - 0.1).abs() < 1e-9 && (ext[1] - 0.3).abs() < 1e-9, "{ext:?}");
        assert!((r.center - Vector2::new(1.0, -2.0)).norm() < 1e-9);
    }

    #[test]
    fn ransac_finds_the_floor_among_clutter() {
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                pts.push(Vector3::new(i as f64 * 0.01, j as f64 * 0.01, 0.75));
            }
        }
        for i in 0..300 {
            pts.push(Vector3::new(
                (i % 17) as f64 * 0.02,
                (i % 13) as f64 * 0.02,
                0.8 + (i % 7) as f64 * 0.01,
            ));
        }
        for tilt_deg in [30.0, 0.0] {
            let p = support_plane(&pts, &Vector3::z(), tilt_deg, 0.004, Support::Highest, true, 1).unwrap();
            assert!((p.offset - 0.75).abs() < 1e-6 && (p.normal - Vector3::z()).norm() < 1e-6, "{p:?}");
        }
    }

    #[test]
    fn the_highest_well_supported_level_is_the_support() {
        // Around an object on a shelf board (z = 0.4, 600 points), more of the floor (z = 0, 1400)
        // shows; a few points of a box lid higher up (z = 0.5, 100: under a fifth) are not a support.
        let level = |z: f64, n: usize| {
            (0..n).map(move |i| Vector3::new((i % 40) as f64 * 0.01, (i / 40) as f64 * 0.01, z))
        };
        let pts: Vec<Vector3<f64>> = level(0.0, 1400).chain(level(0.4, 600)).chain(level(0.5, 100)).collect();
        for tilt_deg in [0.0, 10.0] {
            let p = support_plane(&pts, &Vector3::z(), tilt_deg, 0.004, Support::Highest, true, 2).unwrap();
            assert!((p.offset - 0.4).abs() < 1e-9, "tilt {tilt_deg}: {p:?}");
            // Classic RANSAC takes the floor.
            let p = support_plane(&pts, &Vector3::z(), tilt_deg, 0.004, Support::Largest, true, 2).unwrap();
            assert!(p.offset.abs() < 1e-9, "tilt {tilt_deg}: {p:?}");
        }
        // Nothing with a fifth of the points: no support.
        let sparse: Vec<Vector3<f64>> = (0..12).flat_map(|k| level(k as f64 * 0.05, 20)).collect();
        assert_eq!(support_plane(&sparse, &Vector3::z(), 0.0, 0.004, Support::Highest, true, 3), None);
    }
}

//! How objects rest in a suite's scenes: the pose distribution per domain (upright, tilted, lying,
//! upside down), real versus procedural models, settle quality, and — for a run folder — the same
//! over the evaluated objects and the number of evaluated objects per camera view. `posebench poses
//! DIR` prints it; `reports/scenes.md` quotes it.
//!
//! The tilt of an object is the angle between its y axis (up in its canonical frame) and world up
//! (+z). Classes: **upright** ≤ 15°, **lying** 75–105°, **upside down** ≥ 165°, **tilted** the rest.
//! The tilt *modulo symmetry* is the least tilt over the object's symmetry group (an upside-down can
//! is a can standing; a lying lemon is a lemon in its canonical pose): what a pose estimator must
//! actually recover. The target counts the plain tilt; both are reported.

use nalgebra::{Matrix3, Vector3};
use posebench_core::{Scene, SymmetryGroup};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// Upright up to this tilt, degrees.
pub const UPRIGHT_MAX_DEG: f64 = 15.0;

/// Rest class of a tilt.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RestClass {
    /// y within 15° of up.
    Upright,
    /// 15–75° or 105–165°.
    Tilted,
    /// 75–105°: on its side.
    Lying,
    /// y within 15° of down.
    UpsideDown,
}

impl RestClass {
    /// The class of a tilt in degrees.
    pub fn of(tilt_deg: f64) -> Self {
        if tilt_deg <= UPRIGHT_MAX_DEG {
            RestClass::Upright
        } else if tilt_deg >= 180.0 - UPRIGHT_MAX_DEG {
            RestClass::UpsideDown
        } else if (75.0..=105.0).contains(&tilt_deg) {
            RestClass::Lying
        } else {
            RestClass::Tilted
        }
    }
}

fn angle_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    (a.dot(b) / (a.norm() * b.norm())).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The angle between the object's y axis and world up, degrees.
pub fn tilt_deg(world_from_object: &Matrix3<f64>) -> f64 {
    angle_deg(&world_from_object.column(1).into_owned(), &Vector3::z())
}

/// The least tilt over the symmetry group: `min_g angle(R·g·ŷ, up)`.
pub fn tilt_mod_symmetry_deg(world_from_object: &Matrix3<f64>, group: SymmetryGroup) -> f64 {
    if group == SymmetryGroup::Any {
        return 0.0;
    }
    posebench_metrics::symmetry::group_elements(group)
        .iter()
        .map(|g| tilt_deg(&(world_from_object * g)))
        .fold(tilt_deg(world_from_object), f64::min)
}

/// Counts of one group of objects.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PoseCounts {
    /// Objects.
    pub n: usize,
    /// Per rest class of the plain tilt.
    pub classes: BTreeMap<RestClass, usize>,
    /// Objects whose plain tilt exceeds 15°.
    pub not_upright: usize,
    /// Objects whose tilt modulo symmetry exceeds 15°.
    pub not_upright_mod_symmetry: usize,
    /// Real meshes (asset models) among them.
    pub real: usize,
    /// At rest after settling.
    pub at_rest: usize,
}

impl PoseCounts {
    fn add(&mut self, tilt: f64, tilt_sym: f64, real: bool, at_rest: bool) {
        self.n += 1;
        *self.classes.entry(RestClass::of(tilt)).or_default() += 1;
        self.not_upright += usize::from(tilt > UPRIGHT_MAX_DEG);
        self.not_upright_mod_symmetry += usize::from(tilt_sym > UPRIGHT_MAX_DEG);
        self.real += usize::from(real);
        self.at_rest += usize::from(at_rest);
    }

    /// Share of not-upright objects (0 when empty).
    pub fn not_upright_share(&self) -> f64 {
        if self.n == 0 { 0.0 } else { self.not_upright as f64 / self.n as f64 }
    }
}

/// The distribution of a set of scenes, all objects or the evaluated ones.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PoseDistribution {
    /// Every object together.
    pub all: PoseCounts,
    /// Per domain.
    pub per_domain: BTreeMap<String, PoseCounts>,
}

/// Whether a model id is a real mesh: procedural ids are `category#variant`, asset ids the
/// manifest's.
pub fn is_real(model_id: &str) -> bool {
    !model_id.contains('#')
}

/// The pose distribution of the objects of `scenes` that `keep(scene, instance_id)` admits.
pub fn distribution(scenes: &[Scene], keep: impl Fn(&Scene, u32) -> bool) -> PoseDistribution {
    let mut out = PoseDistribution::default();
    for s in scenes {
        let domain = s.domain.to_string();
        for o in s.objects.iter().filter(|o| keep(s, o.instance_id)) {
            let r = o.world_from_object.rotation.matrix();
            let (t, ts) = (tilt_deg(r), tilt_mod_symmetry_deg(r, o.symmetry.group()));
            let (real, rest) = (is_real(&o.model_id), o.settle.at_rest);
            out.all.add(t, ts, real, rest);
            out.per_domain.entry(domain.clone()).or_default().add(t, ts, real, rest);
        }
    }
    out
}

/// Evaluated objects per camera view of a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ViewCounts {
    /// `(scene_id, view) → evaluated objects`, every view the run rendered (zero included).
    pub per_view: BTreeMap<String, usize>,
    /// The least over views.
    pub min: usize,
    /// Views with fewer than three.
    pub below_three: Vec<String>,
}

/// The per-view counts from the evaluated `(scene_id, view)` pairs (one per evaluated object) and
/// the list of every rendered view.
pub fn view_counts(views: &BTreeSet<(String, String)>, evaluated: &[(String, String)]) -> ViewCounts {
    let mut per_view: BTreeMap<String, usize> = views.iter().map(|(s, v)| (format!("{s}/{v}"), 0)).collect();
    for (s, v) in evaluated {
        *per_view.entry(format!("{s}/{v}")).or_default() += 1;
    }
    let min = per_view.values().copied().min().unwrap_or(0);
    let below_three = per_view.iter().filter(|(_, n)| **n < 3).map(|(k, _)| k.clone()).collect();
    ViewCounts { per_view, min, below_three }
}

/// A markdown table of a distribution.
pub fn markdown(d: &PoseDistribution) -> String {
    let pct = |k: usize, n: usize| {
        if n == 0 { "–".to_owned() } else { format!("{:.1} %", 100.0 * k as f64 / n as f64) }
    };
    let mut s = String::from(
        "| domain | objects | upright | tilted | lying | upside down | not upright | not upright mod symmetry | real meshes | at rest |\n\
         |:--|--:|--:|--:|--:|--:|--:|--:|--:|--:|\n",
    );
    let rows = d.per_domain.iter().map(|(k, v)| (k.as_str(), v)).chain([("all", &d.all)]);
    for (name, c) in rows {
        let class = |k: RestClass| c.classes.get(&k).copied().unwrap_or(0);
        s.push_str(&format!(
            "| {name} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            c.n,
            class(RestClass::Upright),
            class(RestClass::Tilted),
            class(RestClass::Lying),
            class(RestClass::UpsideDown),
            pct(c.not_upright, c.n),
            pct(c.not_upright_mod_symmetry, c.n),
            c.real,
            pct(c.at_rest, c.n),
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;
    use posebench_core::Axis;

    #[test]
    fn tilts_and_classes() {
        let up = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        assert!(tilt_deg(up.matrix()) < 1e-9);
        assert_eq!(RestClass::of(tilt_deg(up.matrix())), RestClass::Upright);
        let side = Rotation3::identity();
        assert!((tilt_deg(side.matrix()) - 90.0).abs() < 1e-9);
        assert_eq!(RestClass::of(90.0), RestClass::Lying);
        let down = Rotation3::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2);
        assert_eq!(RestClass::of(tilt_deg(down.matrix())), RestClass::UpsideDown);
        assert_eq!(RestClass::of(40.0), RestClass::Tilted);
        assert_eq!(RestClass::of(140.0), RestClass::Tilted);
        // An upside-down can (y-cylinder) is a standing can; an upside-down mug (none) is not.
        assert!(tilt_mod_symmetry_deg(down.matrix(), SymmetryGroup::Cylinder(Axis::Y)) < 1e-6);
        assert!((tilt_mod_symmetry_deg(down.matrix(), SymmetryGroup::None) - 180.0).abs() < 1e-6);
        // A lemon (z-cylinder) lying with its axis horizontal is in its canonical pose, whatever
        // its roll: rolled by 50° about its axis it is still not tilted modulo symmetry.
        let rolled = up * Rotation3::from_axis_angle(&Vector3::z_axis(), 50f64.to_radians());
        assert!((tilt_deg(rolled.matrix()) - 50.0).abs() < 1e-6);
        assert!(tilt_mod_symmetry_deg(rolled.matrix(), SymmetryGroup::Cylinder(Axis::Z)) < 2.0);
        // Standing on its tip it is lying modulo symmetry too: its y is horizontal whatever the roll.
        let on_tip = Rotation3::identity();
        assert!(
            (tilt_mod_symmetry_deg(on_tip.matrix(), SymmetryGroup::Cylinder(Axis::Z)) - 90.0).abs() < 1e-6
        );
    }

    #[test]
    fn view_counts_keep_empty_views() {
        let views: BTreeSet<(String, String)> =
            [("s", "a"), ("s", "b")].iter().map(|(s, v)| (s.to_string(), v.to_string())).collect();
        let evaluated = vec![("s".to_string(), "a".to_string()); 4];
        let c = view_counts(&views, &evaluated);
        assert_eq!(c.per_view["s/a"], 4);
        assert_eq!(c.min, 0);
        assert_eq!(c.below_three, ["s/b"]);
    }
}

//! Omni6DPose symmetry labels and the 19 named symmetry groups they reduce to.
//!
//! A [`SymLabel`] is the annotation form of `cutoop.rotation.SymLabel`: an `any` flag (the object is
//! symmetric under every rotation, a sphere) plus one tag per object axis. `SymLabel::group` reduces
//! it to a [`SymmetryGroup`] exactly as `SymLabel.__str__` does (shared/metrics/spec.md §2). The group's
//! rotation elements live in `posebench-metrics`, which is the only place that needs them.

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// An object axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// The object's x axis.
    X,
    /// The object's y axis.
    Y,
    /// The object's z axis.
    Z,
}

impl Axis {
    /// 0, 1 or 2.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }

    /// The axis of index 0, 1 or 2.
    pub fn from_index(i: usize) -> Option<Axis> {
        [Axis::X, Axis::Y, Axis::Z].get(i).copied()
    }

    fn letter(self) -> char {
        ['x', 'y', 'z'][self.index()]
    }
}

/// The symmetry of an object about one of its axes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AxisSymmetry {
    /// No rotational symmetry about this axis.
    #[default]
    None,
    /// Any rotation about this axis (a body of revolution).
    Any,
    /// A 180° rotation about this axis.
    Half,
    /// A 90° rotation about this axis.
    Quarter,
}

impl AxisSymmetry {
    /// The GenPose2 integer code: none 0, any 1, half 2, quarter 3.
    pub fn code(self) -> u8 {
        match self {
            AxisSymmetry::None => 0,
            AxisSymmetry::Any => 1,
            AxisSymmetry::Half => 2,
            AxisSymmetry::Quarter => 3,
        }
    }

    /// The tag of a GenPose2 integer code.
    pub fn from_code(code: u8) -> Option<Self> {
        [AxisSymmetry::None, AxisSymmetry::Any, AxisSymmetry::Half, AxisSymmetry::Quarter]
            .get(code as usize)
            .copied()
    }
}

/// The Omni6DPose symmetry annotation (`cutoop.rotation.SymLabel`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SymLabel {
    /// Symmetric under every rotation.
    pub any: bool,
    /// Symmetry about the object's x axis.
    pub x: AxisSymmetry,
    /// Symmetry about the object's y axis.
    pub y: AxisSymmetry,
    /// Symmetry about the object's z axis.
    pub z: AxisSymmetry,
}

impl SymLabel {
    /// No symmetry.
    pub const NONE: SymLabel =
        SymLabel { any: false, x: AxisSymmetry::None, y: AxisSymmetry::None, z: AxisSymmetry::None };

    /// Of the directions the object's up axis (y) takes under its symmetries, the one nearest world up,
    /// for an object at `world_from_object`: an object that looks the same after a symmetry stands
    /// upright when any of them points up. The discrete part of the group (the half and quarter turns
    /// of the label) is walked as an orbit of y; an axis of revolution sweeps each of those directions
    /// round a cone, of which the point nearest vertical is taken.
    pub fn nearest_up(&self, world_from_object: &Rotation3<f64>) -> Vector3<f64> {
        use AxisSymmetry as A;
        let z = Vector3::z();
        if self.group() == SymmetryGroup::Any {
            return z;
        }
        let unit = |a: Axis| Vector3::ith(a.index(), 1.0);
        let mut turns = Vec::new();
        let mut revolution = None;
        for a in [Axis::X, Axis::Y, Axis::Z] {
            let angle = match self.axis(a) {
                A::None => continue,
                A::Any => {
                    revolution = Some(world_from_object * unit(a));
                    continue;
                }
                A::Half => std::f64::consts::PI,
                A::Quarter => std::f64::consts::FRAC_PI_2,
            };
            turns.push(Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(unit(a)), angle));
        }
        // The orbit of y under the discrete turns (at most six directions of a cube's axes).
        let mut orbit = vec![Vector3::y()];
        let mut k = 0;
        while k < orbit.len() {
            for t in &turns {
                let d = t * orbit[k];
                if orbit.iter().all(|o| (o - d).norm() > 1e-9) {
                    orbit.push(d);
                }
            }
            k += 1;
        }
        let best_on = |b: Vector3<f64>| -> Vector3<f64> {
            let Some(a) = revolution else { return b };
            // The cone of b about a: its component along a stays, the rest turns towards up.
            let along = a * b.dot(&a);
            let (r, zp) = ((b - along).norm(), z - a * z.dot(&a));
            if zp.norm() < 1e-9 { b } else { along + zp.normalize() * r }
        };
        orbit
            .into_iter()
            .map(|d| best_on(world_from_object * d))
            .max_by(|u, v| u.z.total_cmp(&v.z))
            .unwrap_or_else(|| world_from_object * Vector3::y())
    }

    /// How far an object at `world_from_object` rests from upright, degrees: the angle from
    /// vertical of [`SymLabel::nearest_up`].
    pub fn upright_err_deg(&self, world_from_object: &Rotation3<f64>) -> f64 {
        self.nearest_up(world_from_object).z.clamp(-1.0, 1.0).acos().to_degrees()
    }

    /// A label with one tag on one axis.
    pub fn about(axis: Axis, tag: AxisSymmetry) -> SymLabel {
        let mut label = SymLabel::NONE;
        label.set(axis, tag);
        label
    }

    /// The tag of one axis.
    pub fn axis(&self, axis: Axis) -> AxisSymmetry {
        [self.x, self.y, self.z][axis.index()]
    }

    fn set(&mut self, axis: Axis, tag: AxisSymmetry) {
        match axis {
            Axis::X => self.x = tag,
            Axis::Y => self.y = tag,
            Axis::Z => self.z = tag,
        }
    }

    /// The GenPose2 four-integer form `[any, x, y, z]`.
    pub fn to_codes(&self) -> [u8; 4] {
        [u8::from(self.any), self.x.code(), self.y.code(), self.z.code()]
    }

    /// Parses the GenPose2 four-integer form `[any, x, y, z]`.
    pub fn from_codes(codes: [u8; 4]) -> Option<SymLabel> {
        Some(SymLabel {
            any: match codes[0] {
                0 => false,
                1 => true,
                _ => return None,
            },
            x: AxisSymmetry::from_code(codes[1])?,
            y: AxisSymmetry::from_code(codes[2])?,
            z: AxisSymmetry::from_code(codes[3])?,
        })
    }

    /// Reduces the label to its named group (`SymLabel.__str__` in cutoop, spec §2).
    pub fn group(&self) -> SymmetryGroup {
        let axes = [Axis::X, Axis::Y, Axis::Z];
        let with = |tag: AxisSymmetry| axes.into_iter().filter(move |&a| self.axis(a) == tag);
        let n_any = with(AxisSymmetry::Any).count();
        let n_quarter = with(AxisSymmetry::Quarter).count();
        let n_half = with(AxisSymmetry::Half).count();
        if self.any || n_any >= 2 || (n_any >= 1 && n_quarter >= 1) {
            return SymmetryGroup::Any;
        }
        if n_any == 1 {
            let a = with(AxisSymmetry::Any).next().unwrap_or(Axis::X);
            return if n_half >= 1 { SymmetryGroup::Cylinder(a) } else { SymmetryGroup::Cone(a) };
        }
        if n_quarter >= 2 {
            return SymmetryGroup::Cube;
        }
        if n_quarter == 1 {
            let a = with(AxisSymmetry::Quarter).next().unwrap_or(Axis::X);
            return if n_half >= 1 { SymmetryGroup::SquareTube(a) } else { SymmetryGroup::SquarePyramid(a) };
        }
        match n_half {
            0 => SymmetryGroup::None,
            1 => SymmetryGroup::Flip(with(AxisSymmetry::Half).next().unwrap_or(Axis::X)),
            _ => SymmetryGroup::Box,
        }
    }
}

/// One of the 19 named symmetry groups of spec §2. `a-…` names carry their axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SymmetryGroup {
    /// No symmetry.
    None,
    /// 180° about one axis (`a-flip`).
    Flip(Axis),
    /// 180° about each axis (`box`).
    Box,
    /// 90° about one axis (`a-square-pyramid`).
    SquarePyramid(Axis),
    /// 90° about one axis and 180° about the others (`a-square-tube`).
    SquareTube(Axis),
    /// The 24 rotations of a cube (`cube`).
    Cube,
    /// Any rotation about one axis (`a-cone`).
    Cone(Axis),
    /// Any rotation about one axis plus a flip across it (`a-cylinder`).
    Cylinder(Axis),
    /// Every rotation (`any`, a sphere).
    Any,
}

impl SymmetryGroup {
    /// All 19 groups, in a fixed order.
    pub fn all() -> Vec<SymmetryGroup> {
        let mut out = vec![SymmetryGroup::None, SymmetryGroup::Box, SymmetryGroup::Cube];
        for a in [Axis::X, Axis::Y, Axis::Z] {
            out.extend([
                SymmetryGroup::Flip(a),
                SymmetryGroup::SquarePyramid(a),
                SymmetryGroup::SquareTube(a),
                SymmetryGroup::Cone(a),
                SymmetryGroup::Cylinder(a),
            ]);
        }
        out.push(SymmetryGroup::Any);
        out
    }

    /// A label that reduces to this group.
    pub fn canonical_label(self) -> SymLabel {
        use AxisSymmetry::{Any, Half, Quarter};
        let other = |a: Axis| Axis::from_index((a.index() + 1) % 3).unwrap_or(Axis::X);
        match self {
            SymmetryGroup::None => SymLabel::NONE,
            SymmetryGroup::Flip(a) => SymLabel::about(a, Half),
            SymmetryGroup::Box => SymLabel { any: false, x: Half, y: Half, z: Half },
            SymmetryGroup::SquarePyramid(a) => SymLabel::about(a, Quarter),
            SymmetryGroup::SquareTube(a) => {
                let mut l = SymLabel::about(a, Quarter);
                l.set(other(a), Half);
                l
            }
            SymmetryGroup::Cube => SymLabel { any: false, x: Quarter, y: Quarter, z: Quarter },
            SymmetryGroup::Cone(a) => SymLabel::about(a, Any),
            SymmetryGroup::Cylinder(a) => {
                let mut l = SymLabel::about(a, Any);
                l.set(other(a), Half);
                l
            }
            SymmetryGroup::Any => SymLabel { any: true, ..SymLabel::NONE },
        }
    }

    /// Whether the group has more than the identity (ADD-S is used instead of ADD for these).
    pub fn is_symmetric(self) -> bool {
        self != SymmetryGroup::None
    }
}

impl fmt::Display for SymmetryGroup {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SymmetryGroup::None => f.write_str("none"),
            SymmetryGroup::Flip(a) => write!(f, "{}-flip", a.letter()),
            SymmetryGroup::Box => f.write_str("box"),
            SymmetryGroup::SquarePyramid(a) => write!(f, "{}-square-pyramid", a.letter()),
            SymmetryGroup::SquareTube(a) => write!(f, "{}-square-tube", a.letter()),
            SymmetryGroup::Cube => f.write_str("cube"),
            SymmetryGroup::Cone(a) => write!(f, "{}-cone", a.letter()),
            SymmetryGroup::Cylinder(a) => write!(f, "{}-cylinder", a.letter()),
            SymmetryGroup::Any => f.write_str("any"),
        }
    }
}

/// A symmetry name that is none of the 19.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown symmetry {0:?}; expected one of: {names}", names = SymmetryGroup::all().iter().map(ToString::to_string).collect::<Vec<_>>().join(", "))]
pub struct UnknownSymmetry(pub String);

impl FromStr for SymmetryGroup {
    type Err = UnknownSymmetry;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SymmetryGroup::all()
            .into_iter()
            .find(|g| g.to_string() == s)
            .ok_or_else(|| UnknownSymmetry(s.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn turn(axis: Vector3<f64>, deg: f64) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), deg.to_radians())
    }

    #[test]
    fn a_lying_round_tool_is_upright_however_it_rolled() {
        // A marker (cone about its long axis z) lying with z along world x: y may point anywhere
        // in the world's y–z plane. Rolled by 22.5° it is as upright as before.
        let cone = SymmetryGroup::Cone(Axis::Z).canonical_label();
        let upright = turn(Vector3::x(), 90.0);
        let lying = turn(Vector3::z(), 90.0) * upright;
        assert!((lying * Vector3::z() - Vector3::x()).norm() < 1e-9);
        assert!((lying * Vector3::y() - Vector3::z()).norm() < 1e-9);
        let rolled = turn(Vector3::x(), 22.5) * lying;
        assert!(cone.upright_err_deg(&rolled) < 1e-6);
        assert!((SymLabel::NONE.upright_err_deg(&rolled) - 22.5).abs() < 1e-6);
        // Its long axis tipped 30° out of the horizontal: 30° from upright.
        let tipped = turn(Vector3::y(), -30.0) * lying;
        assert!((cone.upright_err_deg(&tipped) - 30.0).abs() < 1e-6);
        let up = cone.nearest_up(&tipped);
        assert!(((tipped * Vector3::z()).dot(&up)).abs() < 1e-9, "the nearest up stays across the axis");
    }

    #[test]
    fn discrete_symmetries_offer_their_orbit_of_y() {
        let upright = turn(Vector3::x(), 90.0); // object y along world z
        let upside_down = turn(Vector3::x(), 180.0) * upright;
        let on_side = turn(Vector3::y(), -90.0) * upright; // object x points up
        assert!((on_side * Vector3::x() - Vector3::z()).norm() < 1e-9);
        let err = |r: &Rotation3<f64>, g: SymmetryGroup| g.canonical_label().upright_err_deg(r);
        assert!((err(&upside_down, SymmetryGroup::None) - 180.0).abs() < 1e-6);
        assert!(err(&upside_down, SymmetryGroup::Box) < 1e-6);
        assert!(err(&upside_down, SymmetryGroup::Cylinder(Axis::Y)) < 1e-6);
        // A cone about y (a funnel) does not flip.
        assert!((err(&upside_down, SymmetryGroup::Cone(Axis::Y)) - 180.0).abs() < 1e-6);
        // A quarter turn about z takes y to x; a half turn about x does not.
        assert!(err(&on_side, SymmetryGroup::SquarePyramid(Axis::Z)) < 1e-6);
        assert!((err(&on_side, SymmetryGroup::Flip(Axis::X)) - 90.0).abs() < 1e-6);
        assert!(err(&on_side, SymmetryGroup::Cube) < 1e-6);
        assert!(err(&upright, SymmetryGroup::None) < 1e-6);
        assert!(err(&turn(Vector3::new(1.0, 2.0, 3.0), 77.0), SymmetryGroup::Any) < 1e-9);
    }

    #[test]
    fn nineteen_distinct_names_that_round_trip() {
        let all = SymmetryGroup::all();
        assert_eq!(all.len(), 19);
        for g in &all {
            assert_eq!(g.to_string().parse::<SymmetryGroup>().unwrap(), *g);
            assert_eq!(g.canonical_label().group(), *g, "canonical label of {g}");
        }
        assert!("y-sphere".parse::<SymmetryGroup>().is_err());
    }

    #[test]
    fn reduction_rules_of_cutoop() {
        use AxisSymmetry::{Any, Half, None, Quarter};
        let l = |x, y, z| SymLabel { any: false, x, y, z };
        assert_eq!(l(Any, Any, None).group(), SymmetryGroup::Any);
        assert_eq!(l(Quarter, Any, None).group(), SymmetryGroup::Any);
        assert_eq!(l(Quarter, None, Quarter).group(), SymmetryGroup::Cube);
        assert_eq!(l(Half, Quarter, None).group(), SymmetryGroup::SquareTube(Axis::Y));
        assert_eq!(l(None, None, Quarter).group(), SymmetryGroup::SquarePyramid(Axis::Z));
        assert_eq!(l(Half, Half, None).group(), SymmetryGroup::Box);
        assert_eq!(l(None, Half, None).group(), SymmetryGroup::Flip(Axis::Y));
        assert_eq!(l(Half, Any, None).group(), SymmetryGroup::Cylinder(Axis::Y));
        assert_eq!(l(None, None, Any).group(), SymmetryGroup::Cone(Axis::Z));
        assert_eq!(SymLabel { any: true, ..SymLabel::NONE }.group(), SymmetryGroup::Any);
        assert_eq!(SymLabel::from_codes([0, 2, 1, 0]).unwrap().group(), SymmetryGroup::Cylinder(Axis::Y));
        assert!(SymLabel::from_codes([0, 4, 0, 0]).is_none());
    }

    #[test]
    fn label_json_uses_cutoop_tags() {
        let l: SymLabel = serde_json::from_str(r#"{"any":false,"x":"half","y":"any","z":"none"}"#).unwrap();
        assert_eq!(l.group(), SymmetryGroup::Cylinder(Axis::Y));
        assert!(
            serde_json::from_str::<SymLabel>(r#"{"any":false,"x":"halfish","y":"any","z":"none"}"#).is_err()
        );
    }
}

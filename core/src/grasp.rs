//! Grasps: the grippers' geometry (two parallel-jaw hands and three suction cups), a planned grasp,
//! and what became of it.
//!
//! **TCP frame** of a parallel-jaw hand (as the Franka hand's): `z` is the approach direction (from
//! the palm towards the object), `y` the closing direction (the fingers move along ±y), `x = y × z`
//! across the finger width. The origin is the centre of the finger pads, halfway between the
//! fingers. Fingers span `z ∈ [−finger_depth/2, +finger_depth/2]`; the palm lies behind them,
//! `z < −finger_depth/2`.
//!
//! **TCP frame** of the suction cup: `z` is the cup's axis, pointing from the tool into the surface;
//! the origin is the centre of the cup's lip. The rigid tool lies behind it, `z < −bellows_m`.

use crate::Pose;
use serde::{Deserialize, Serialize};

/// A parallel-jaw gripper. `Default` is a Franka Emika Panda hand.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GripperSpec {
    /// Largest distance between the finger pads, m. Franka: 0.08.
    pub max_opening_m: f64,
    /// Finger length along the approach axis, m. Franka: about 0.05.
    pub finger_depth_m: f64,
    /// Finger width along TCP x, m.
    pub finger_width_m: f64,
    /// Finger thickness along the closing axis, m.
    pub finger_thickness_m: f64,
    /// Palm size (TCP x, y, z), m. Franka hand: 0.063 × 0.2045 × 0.0584 (the finger base sits 0.0584 m
    /// in front of the flange).
    pub palm_size_m: [f64; 3],
    /// Force limit of each finger motor, N (Franka: 70 N continuous).
    pub max_force_n: f64,
    /// Closing speed of each finger, m/s.
    pub closing_speed_mps: f64,
    /// Friction of the finger pads.
    pub pad_friction: f64,
    /// Mass of one finger, kg.
    pub finger_mass_kg: f64,
}

impl Default for GripperSpec {
    fn default() -> Self {
        GripperSpec {
            max_opening_m: 0.08,
            finger_depth_m: 0.05,
            finger_width_m: 0.02,
            finger_thickness_m: 0.012,
            palm_size_m: [0.063, 0.2045, 0.0584],
            max_force_n: 70.0,
            closing_speed_mps: 0.1,
            pad_friction: 1.0,
            finger_mass_kg: 0.1,
        }
    }
}

/// Room left on each side when a hand is pre-shaped to a grasp, m: the fingers open to the planned
/// width plus this on each side (at most fully), as a commanded gripper width does, instead of the
/// full stroke that would sweep the neighbours.
pub const PRESHAPE_CLEARANCE_M: f64 = 0.01;

impl GripperSpec {
    /// How far the fingers open before closing on a grasp of planned width `width_m`, m.
    pub fn preshape_m(&self, width_m: f64) -> f64 {
        (width_m + 2.0 * PRESHAPE_CLEARANCE_M).min(self.max_opening_m)
    }

    /// The Franka Emika Panda hand (the default).
    pub fn franka() -> Self {
        GripperSpec::default()
    }

    /// A wide parallel gripper of the Robotiq 2F-140 class: 140 mm stroke, 125 N grip force, pads
    /// 27 mm wide and about 55 mm long, a body about 75 × 210 × 120 mm behind the pads (the
    /// linkage of the open fingers included), 150 mm/s per finger.
    pub fn wide() -> Self {
        GripperSpec {
            max_opening_m: 0.14,
            finger_depth_m: 0.055,
            finger_width_m: 0.027,
            finger_thickness_m: 0.015,
            palm_size_m: [0.075, 0.21, 0.12],
            max_force_n: 125.0,
            closing_speed_mps: 0.15,
            pad_friction: 1.0,
            finger_mass_kg: 0.15,
        }
    }
}

/// A vacuum suction cup on a rigid tool. The seal is judged on the true geometry under the cup; the
/// hold is the vacuum's pull over the sealed area against weight and inertia, and shear by friction
/// of the lip (see `posebench_scenes::grasp`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SuctionSpec {
    /// Radius of the cup's lip, m. Default 0.02 (a 40 mm bellows cup).
    pub cup_radius_m: f64,
    /// Pressure difference the vacuum generator holds under a sealed cup, Pa. Default 60 000
    /// (−0.6 bar, a common ejector).
    pub vacuum_pa: f64,
    /// Stroke of the bellows, m: how far the lip conforms to a tilted surface before the rigid tool
    /// touches it. Default 0.015.
    pub bellows_m: f64,
    /// Largest deviation of the surface under the lip's circle from a plane for a seal, m.
    /// Default 0.0015.
    pub seal_flatness_m: f64,
    /// Depth of the cup inside its lip, m: how far the surface inside may rise into it. Default 0.008.
    pub cup_depth_m: f64,
    /// Largest angle between the cup's axis and the surface normal for a seal, degrees. Default 20.
    pub seal_max_tilt_deg: f64,
    /// Friction of the lip on the surface. Default 0.5.
    pub lip_friction: f64,
    /// Radius of the rigid tool behind the cup, m. Default 0.025.
    pub tool_radius_m: f64,
    /// Length of the rigid tool, m. Default 0.15.
    pub tool_length_m: f64,
    /// Drift of the object from where the cup took it (at the lip) that breaks the seal, m.
    /// Default 0.005.
    pub seal_break_m: f64,
    /// Tilt of the object from where the cup took it that breaks the seal, degrees. Default 8.
    pub seal_break_deg: f64,
    /// Whether the cup is planned on sideways faces too (shelves, stacked cartons), or only from
    /// above. Default true; the bellows cup: false.
    #[serde(default = "yes")]
    pub side_faces: bool,
}

fn yes() -> bool {
    true
}

impl Default for SuctionSpec {
    fn default() -> Self {
        SuctionSpec {
            cup_radius_m: 0.02,
            vacuum_pa: 60_000.0,
            bellows_m: 0.015,
            seal_flatness_m: 0.0015,
            cup_depth_m: 0.008,
            seal_max_tilt_deg: 20.0,
            lip_friction: 0.5,
            tool_radius_m: 0.025,
            tool_length_m: 0.15,
            seal_break_m: 0.005,
            seal_break_deg: 8.0,
            side_faces: true,
        }
    }
}

impl SuctionSpec {
    /// A soft 2.5-fold bellows cup of the class sold for fruit, vegetables and cans: the same 40 mm
    /// lip and vacuum as the default cup, a soft lip that closes over a surface up to 4 mm out of
    /// plane (a lying can, a lemon: the flat cup's lip seals within 1.5 mm only), a deeper cup
    /// (12 mm) and a longer stroke (25 mm) that follow a curved or tilted surface up to 30°. Its
    /// hold is modelled as the flat cup's (the same spring, peel and drift limits). Planned from
    /// above only: held sideways, a bellows' folds let the load sag and peel, and a flat cup is the
    /// tool for vertical faces.
    pub fn bellows() -> Self {
        SuctionSpec {
            bellows_m: 0.025,
            seal_flatness_m: 0.004,
            cup_depth_m: 0.012,
            seal_max_tilt_deg: 30.0,
            side_faces: false,
            ..SuctionSpec::default()
        }
    }

    /// A large flat vacuum pad for cartons: 80 mm across (four times the 40 mm cup's area: its pull,
    /// and a peeling moment eight times as large), with the flat cup's lip, a shallow 5 mm cup (a
    /// dome such as a 20 cm ball's rises 8 mm into an 80 mm lip: the bellows takes it) and a 10 mm
    /// stroke, on a 45 mm tool. Seals only on a flat face at least 9 cm wide; planned on faces turned
    /// up and sideways.
    pub fn pad() -> Self {
        SuctionSpec {
            cup_radius_m: 0.04,
            bellows_m: 0.01,
            cup_depth_m: 0.005,
            tool_radius_m: 0.045,
            ..SuctionSpec::default()
        }
    }

    /// The vacuum's pull over the whole sealed cup, N.
    pub fn max_pull_n(&self) -> f64 {
        self.vacuum_pa * std::f64::consts::PI * self.cup_radius_m * self.cup_radius_m
    }
}

/// Which gripper a grasp is for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GripperKind {
    /// The Franka hand ([`GripperSpec::franka`]).
    #[default]
    Franka,
    /// The wide parallel gripper ([`GripperSpec::wide`]).
    Wide,
    /// The flat suction cup ([`SuctionSpec::default`]).
    Suction,
    /// The soft bellows cup ([`SuctionSpec::bellows`]).
    Bellows,
    /// The large flat vacuum pad ([`SuctionSpec::pad`]).
    Pad,
}

impl GripperKind {
    /// Every kind, in the order `auto` tries them: the jaws, the pad for wide flat faces, the
    /// bellows cup from above, then the flat cup (which also takes sideways faces).
    pub const ALL: [GripperKind; 5] = [
        GripperKind::Franka,
        GripperKind::Wide,
        GripperKind::Pad,
        GripperKind::Bellows,
        GripperKind::Suction,
    ];

    /// The name used on the command line, in suites and in results.
    pub fn name(self) -> &'static str {
        match self {
            GripperKind::Franka => "franka",
            GripperKind::Wide => "wide",
            GripperKind::Suction => "suction",
            GripperKind::Bellows => "bellows",
            GripperKind::Pad => "pad",
        }
    }

    /// Whether the kind is a suction cup (held by a seal, not by jaws).
    pub fn is_cup(self) -> bool {
        matches!(self, GripperKind::Suction | GripperKind::Bellows | GripperKind::Pad)
    }
}

impl std::fmt::Display for GripperKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The gripper of a run: one of the five, or `auto` (chosen per object from its prediction).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GripperChoice {
    /// The Franka hand.
    #[default]
    Franka,
    /// The wide parallel gripper.
    Wide,
    /// The flat suction cup.
    Suction,
    /// The soft bellows cup.
    Bellows,
    /// The large flat vacuum pad.
    Pad,
    /// Per object, the first of franka, wide, pad, bellows, suction whose planner finds a feasible
    /// grasp from the prediction.
    Auto,
}

impl GripperChoice {
    /// The kinds this choice may use, in the order they are tried.
    pub fn kinds(self) -> &'static [GripperKind] {
        match self {
            GripperChoice::Franka => &GripperKind::ALL[0..1],
            GripperChoice::Wide => &GripperKind::ALL[1..2],
            GripperChoice::Pad => &GripperKind::ALL[2..3],
            GripperChoice::Bellows => &GripperKind::ALL[3..4],
            GripperChoice::Suction => &GripperKind::ALL[4..5],
            GripperChoice::Auto => &GripperKind::ALL,
        }
    }
}

impl std::str::FromStr for GripperChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "franka" => Ok(GripperChoice::Franka),
            "wide" => Ok(GripperChoice::Wide),
            "suction" => Ok(GripperChoice::Suction),
            "bellows" => Ok(GripperChoice::Bellows),
            "pad" => Ok(GripperChoice::Pad),
            "auto" => Ok(GripperChoice::Auto),
            other => Err(format!(
                "unknown gripper {other:?}; expected one of: franka, wide, suction, bellows, pad, auto"
            )),
        }
    }
}

impl std::fmt::Display for GripperChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            GripperChoice::Franka => "franka",
            GripperChoice::Wide => "wide",
            GripperChoice::Suction => "suction",
            GripperChoice::Bellows => "bellows",
            GripperChoice::Pad => "pad",
            GripperChoice::Auto => "auto",
        })
    }
}

/// The five grippers' specifications (`posebench_scenes::grasp::Tool::of` gives a kind's).
/// `Default`: [`GripperSpec::franka`], [`GripperSpec::wide`], [`SuctionSpec::default`],
/// [`SuctionSpec::bellows`], [`SuctionSpec::pad`] (a derived one would make the wide gripper a
/// second Franka hand).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GripperSet {
    /// The Franka hand.
    pub franka: GripperSpec,
    /// The wide parallel gripper.
    #[serde(default = "GripperSpec::wide")]
    pub wide: GripperSpec,
    /// The flat suction cup.
    #[serde(default)]
    pub suction: SuctionSpec,
    /// The bellows cup.
    #[serde(default = "SuctionSpec::bellows")]
    pub bellows: SuctionSpec,
    /// The vacuum pad.
    #[serde(default = "SuctionSpec::pad")]
    pub pad: SuctionSpec,
}

impl Default for GripperSet {
    fn default() -> Self {
        GripperSet {
            franka: GripperSpec::franka(),
            wide: GripperSpec::wide(),
            suction: SuctionSpec::default(),
            bellows: SuctionSpec::bellows(),
            pad: SuctionSpec::pad(),
        }
    }
}

/// How a grasp approaches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Approach {
    /// From above, along −z of the world.
    TopDown,
    /// Horizontally, for tall objects and shelves.
    Side,
    /// A suction cup along the normal of an upward-facing face of the predicted box.
    SuctionTop,
    /// A suction cup along the normal of a sideways face (shelves, stacked cartons).
    SuctionSide,
}

/// A planned grasp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    /// The TCP at the grasp.
    pub world_from_tcp: Pose,
    /// Approach kind.
    pub approach: Approach,
    /// Planned object width between the pads, m.
    pub width_m: f64,
    /// The planner's ranking score (higher is better).
    pub score: f64,
    /// The gripper it is planned for.
    #[serde(default)]
    pub gripper: GripperKind,
    /// The object in the TCP frame at the grasp as the planner believes it (from the prediction):
    /// what the place stage moves by. `None`: no place stage.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tcp_from_object: Option<Pose>,
    /// The predicted box, full sides, m (with `tcp_from_object`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_size_m: Option<nalgebra::Vector3<f64>>,
}

/// What the place stage did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlaceOutcome {
    /// Angle between the object's up axis and world up after it settled, degrees: of the directions
    /// y takes under the category's symmetries, the nearest to up (`SymLabel::nearest_up`).
    pub upright_err_deg: f64,
    /// Horizontal distance of the object's centre from the spot the plan set it down on, cm.
    pub target_err_cm: f64,
}

/// What one executed grasp did. The tiers nest: each implies the one before (`lifted`, `held`,
/// `survived_tug`, `transported`, `placed_upright`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GraspOutcome {
    /// After the 10 cm lift: the object rose with the hand by at least half the lift and is held
    /// (both pads touch it and have not met; the cup: sealed).
    pub lifted: bool,
    /// Still so after holding for 1 s.
    pub held: bool,
    /// Still so after the tug stage.
    pub survived_tug: bool,
    /// Still so after the transport move (30 cm with a 90° turn).
    #[serde(default)]
    pub transported: bool,
    /// Set down on the place table upright (within 10°) and on target (within 2 cm).
    #[serde(default)]
    pub placed_upright: bool,
    /// The place stage's errors, when it ran to the end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub place: Option<PlaceOutcome>,
    /// Finger opening after the lift, m (0 for the suction cup).
    pub opening_after_lift_m: f64,
    /// How far the object rose, m.
    pub object_rise_m: f64,
    /// The first stage that failed and why; `None` when every tier passed.
    pub failure: Option<String>,
    /// Simulation steps.
    pub steps: u32,
}

/// The least-squares plane `z = a·x + b·y + c` through points given in a frame whose z is a cup's
/// axis (the lip's seal test, on the true surface and on the observed points): `[a, b, c]`, or
/// `None` when the points do not fix a plane.
pub fn lip_plane(points: impl IntoIterator<Item = nalgebra::Vector3<f64>>) -> Option<nalgebra::Vector3<f64>> {
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for p in points {
        let row = nalgebra::Vector3::new(p.x, p.y, 1.0);
        ata += row * row.transpose();
        atb += row * p.z;
    }
    ata.lu().solve(&atb)
}

/// The 95 % Wilson score interval of `k` successes in `n` trials, `[low, high]`.
pub fn wilson_ci95(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let z = 1.959_963_984_540_054_f64;
    let n = n as f64;
    let p = k as f64 / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * ((p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt()) / denom;
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_known_values() {
        // 90 of 100: the Wilson interval is [0.8256, 0.9448] (e.g. statsmodels proportion_confint).
        let [lo, hi] = wilson_ci95(90, 100);
        assert!((lo - 0.825_6).abs() < 1e-4, "{lo}");
        assert!((hi - 0.944_8).abs() < 1e-4, "{hi}");
        let [lo, hi] = wilson_ci95(0, 10);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.277_5).abs() < 1e-4, "{hi}");
        assert_eq!(wilson_ci95(0, 0), [0.0, 1.0]);
    }
}

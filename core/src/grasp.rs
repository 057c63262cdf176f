//! Parallel-jaw grasps: the gripper's geometry, a planned grasp, and what became of it.
//!
//! **TCP frame** (as the Franka hand's): `z` is the approach direction (from the palm towards the
//! object), `y` the closing direction (the fingers move along ±y), `x = y × z` across the finger
//! width. The origin is the centre of the finger pads, halfway between the fingers. Fingers span
//! `z ∈ [−finger_depth/2, +finger_depth/2]`; the palm lies behind them, `z < −finger_depth/2`.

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

/// How a grasp approaches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Approach {
    /// From above, along −z of the world.
    TopDown,
    /// Horizontally, for tall objects and shelves.
    Side,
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
}

/// What one executed grasp did. The tiers nest: `held` implies `lifted`, `survived_tug` implies `held`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GraspOutcome {
    /// After the 10 cm lift: the object rose with the hand, touches a finger, and the fingers are more
    /// than 10 % open (VGN's success rule).
    pub lifted: bool,
    /// Still so after holding for 1 s.
    pub held: bool,
    /// Still so after the tug stage.
    pub survived_tug: bool,
    /// Finger opening after the lift, m.
    pub opening_after_lift_m: f64,
    /// How far the object rose, m.
    pub object_rise_m: f64,
    /// The first stage that failed and why; `None` when every tier passed.
    pub failure: Option<String>,
    /// Simulation steps.
    pub steps: u32,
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

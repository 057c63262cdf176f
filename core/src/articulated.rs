//! The articulated tasks (the paper's second task family): open a drawer by its handle, close an
//! opened cabinet door, and open a drawer then pick the object inside. Each is planned from the
//! predicted pose of the part (`drawer_front`, `cabinet_door`, `fridge_door`) and executed in the
//! true scene against the fixture's joint (see `posebench_scenes::articulated`).

use crate::Pose;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Thickness of a drawer front's panel, m.
pub const DRAWER_FRONT_THICKNESS_M: f64 = 0.018;
/// Thickness of a cabinet door's panel, m.
pub const DOOR_THICKNESS_M: f64 = 0.02;
/// How far a handle stands off its panel's front face (to the bar's outer face), m: posts of
/// 29 mm and a 12 mm bar, so a hand closing on the bar has its finger tips 1 cm short of the panel.
pub const HANDLE_DEPTH_M: f64 = 0.041;
/// Side of a handle bar's square section, m.
pub const HANDLE_BAR_M: f64 = 0.012;
/// A door's handle: its bar's centre line lies this far in from the panel's −x edge (the free
/// edge, away from the hinge), m.
pub const DOOR_HANDLE_INSET_M: f64 = 0.05;
/// How far a drawer pull draws the handle, m.
pub const DRAWER_PULL_M: f64 = 0.18;
/// How far past the believed closed angle a door push sweeps, degrees (the hinge's stop ends it).
pub const DOOR_OVERSHOOT_DEG: f64 = 5.0;
/// Where a door push meets the panel: this fraction of its width from the hinge.
pub const DOOR_PUSH_AT: f64 = 0.75;

/// Least travel for an opened drawer, m.
pub const DRAWER_OPEN_MIN_M: f64 = 0.15;
/// Largest opening of a closed door, degrees.
pub const DOOR_CLOSED_MAX_DEG: f64 = 5.0;
/// Least opening of a door the close task starts from, degrees.
pub const DOOR_START_MIN_DEG: f64 = 60.0;

/// Which articulated task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArticulatedTask {
    /// Grasp the drawer front's handle and pull: success when the drawer ran out at least
    /// [`DRAWER_OPEN_MIN_M`].
    OpenDrawer,
    /// Push an opened door (at least [`DOOR_START_MIN_DEG`]) shut: success when it ends within
    /// [`DOOR_CLOSED_MAX_DEG`] of closed.
    CloseDoor,
    /// Open the drawer as above, look again, then pick an object inside it from its new
    /// prediction: success when the drawer opened and the object was lifted.
    DrawerThenPick,
}

impl ArticulatedTask {
    /// Every task, in report order.
    pub const ALL: [ArticulatedTask; 3] =
        [ArticulatedTask::OpenDrawer, ArticulatedTask::CloseDoor, ArticulatedTask::DrawerThenPick];

    /// The name in results and reports.
    pub fn name(self) -> &'static str {
        match self {
            ArticulatedTask::OpenDrawer => "open_drawer",
            ArticulatedTask::CloseDoor => "close_door",
            ArticulatedTask::DrawerThenPick => "drawer_then_pick",
        }
    }
}

impl std::fmt::Display for ArticulatedTask {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A planned drawer pull: the hand closes on the handle's bar at `world_from_tcp` (TCP frame as a
/// grasp's: z the approach, y the closing axis) and pulls by `distance_m` along `pull_world`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DrawerPull {
    /// The TCP on the handle.
    pub world_from_tcp: Pose,
    /// The bar's thickness between the pads, m.
    pub width_m: f64,
    /// Unit direction of the pull (the front's believed normal), world frame.
    pub pull_world: Vector3<f64>,
    /// How far the hand pulls, m.
    pub distance_m: f64,
}

/// A planned door push: a compliant fingertip goes to `contact_world_m` on the door's believed
/// front face along `push_world`, then sweeps about the believed hinge (`hinge_world_m`, unit axis
/// `hinge_axis_world`) by `sweep_rad` (right-handed about the axis).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DoorPush {
    /// Where the fingertip meets the face, m.
    pub contact_world_m: Vector3<f64>,
    /// Unit direction into the face.
    pub push_world: Vector3<f64>,
    /// A point on the believed hinge axis, m.
    pub hinge_world_m: Vector3<f64>,
    /// The believed hinge axis (unit).
    pub hinge_axis_world: Vector3<f64>,
    /// The sweep about the axis, rad: the believed opening and an overshoot.
    pub sweep_rad: f64,
}

/// What an articulated task did in the true scene.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ArticulatedOutcome {
    /// The task's success (see [`ArticulatedTask`]).
    pub success: bool,
    /// A drawer's travel along its runner, m (opening tasks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub opened_m: Option<f64>,
    /// A door's opening before, degrees (the close task).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub door_start_deg: Option<f64>,
    /// A door's opening after, degrees (the close task).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub door_end_deg: Option<f64>,
    /// Drawer then pick: the picked object's instance and whether it was lifted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub picked: Option<(u32, bool)>,
    /// The first stage that failed and why.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// Simulation steps.
    pub steps: u32,
}

impl DrawerPull {
    /// The pull planned from a drawer front's believed pose and box (its canonical frame: panel in
    /// x–y, y up, the handle's bar along x centred on the +z face): the hand approaches along −z
    /// of the front with its closing axis along the front's y, the TCP on the bar's centre line,
    /// and pulls by [`DRAWER_PULL_M`] along the front's +z.
    pub fn plan(world_from_object: &Pose, size_m: &Vector3<f64>) -> DrawerPull {
        let r = world_from_object.rotation;
        let (y, z) = (r * Vector3::y(), r * Vector3::z());
        let bar = world_from_object.transform_point(&nalgebra::Point3::new(
            0.0,
            0.0,
            size_m.z / 2.0 - HANDLE_BAR_M / 2.0,
        ));
        // TCP: z the approach (into the front), y the closing axis (the front's up), x = y × z.
        let tcp_z = -z;
        let tcp_y = y;
        let tcp_x = tcp_y.cross(&tcp_z);
        let rotation = nalgebra::Rotation3::from_basis_unchecked(&[tcp_x, tcp_y, tcp_z]);
        DrawerPull {
            world_from_tcp: Pose::new(rotation, bar.coords),
            width_m: HANDLE_BAR_M,
            pull_world: z,
            distance_m: DRAWER_PULL_M,
        }
    }
}

impl DoorPush {
    /// The push planned from a door's believed pose and box (its canonical frame: panel in x–y, y
    /// up, front +z, the hinge along the +x edge at the panel's mid-thickness) and the direction
    /// its front faces when closed (`closed_front_world`: the cabinet's, known to the workcell as
    /// the place table is). The fingertip meets the front face at [`DOOR_PUSH_AT`] of the width from
    /// the hinge, half-way up, and sweeps about the believed hinge by the believed opening plus
    /// [`DOOR_OVERSHOOT_DEG`].
    pub fn plan(
        world_from_object: &Pose,
        size_m: &Vector3<f64>,
        closed_front_world: &Vector3<f64>,
    ) -> DoorPush {
        let r = world_from_object.rotation;
        let (y, z) = (r * Vector3::y(), r * Vector3::z());
        let face_z = size_m.z / 2.0 - HANDLE_DEPTH_M;
        let p =
            |px: f64, pz: f64| world_from_object.transform_point(&nalgebra::Point3::new(px, 0.0, pz)).coords;
        let hinge = p(size_m.x / 2.0, face_z - DOOR_THICKNESS_M / 2.0);
        let contact = p(size_m.x / 2.0 - DOOR_PUSH_AT * size_m.x, face_z);
        // The believed opening: the turn about the believed hinge axis from the front's normal to
        // the closed front's, both projected on the plane across the axis.
        let flat = |v: &Vector3<f64>| v - y * v.dot(&y);
        let (n, c) = (flat(&z), flat(closed_front_world));
        let angle = n.cross(&c).dot(&y).atan2(n.dot(&c));
        let sweep = angle + angle.signum() * DOOR_OVERSHOOT_DEG.to_radians();
        DoorPush {
            contact_world_m: contact,
            push_world: -z,
            hinge_world_m: hinge,
            hinge_axis_world: y,
            sweep_rad: sweep,
        }
    }
}

#![doc = include_str!("../README.md")]
//!
//! Conventions (see `ARCHITECTURE.md`): SI units inside, transforms named `target_from_source`
//! (`camera_from_object` maps object coordinates to camera coordinates, `x_cam = R x_obj + t`),
//! OpenCV camera frame (x right, y down, z forward), z-depth in metres.

pub mod articulated;
pub mod camera;
pub mod grasp;
pub mod mesh;
pub mod observation;
pub mod pose;
pub mod rng;
pub mod scene;
pub mod symmetry;

pub use articulated::{ArticulatedOutcome, ArticulatedTask, DoorPush, DrawerPull};
pub use camera::CameraIntrinsics;
pub use grasp::{
    Approach, Grasp, GraspOutcome, GripperChoice, GripperKind, GripperSet, GripperSpec, PlaceOutcome,
    SuctionSpec, lip_plane, wilson_ci95,
};
pub use mesh::{Finish, Material, MeshError, TriMesh};
pub use observation::{ObjectQuery, Observation, PoseEstimate, SequenceFrame};
pub use pose::{OrientedBox, Pose, RotationCheckError, check_rotation};
pub use scene::{
    Domain, Fixture, FixtureJoint, Light, ObjectInstance, RemovedObject, Scene, SettleQuality, Split,
};
pub use symmetry::{Axis, AxisSymmetry, SymLabel, SymmetryGroup, UnknownSymmetry};

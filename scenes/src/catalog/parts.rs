//! The parts of articulated fixtures that are evaluated objects of their own: a drawer's front, a
//! cabinet door and a supermarket fridge's door, each with its handle (the thin planar objects the
//! paper names as failure cases).
//! They are zero-shot categories, but no suite's pool holds them: a layout builds one where it
//! builds its drawer or door (see [`crate::layout`]), attached to the fixture's body on its joint.
//!
//! What a planner may know of them is their canonical frame, documented here and in
//! [`PART_FRAME`]: the panel lies in the x–y plane, y up, its front (the handle side) towards +z;
//! the bounding box's centre is the object's origin, so the panel's front face is at
//! `z = size_z/2 − handle_depth` and the handle's outer face at `z = size_z/2`.

use super::category::Category;
use crate::shapes::{Shape, cuboid};
use posebench_core::Domain::{Household, Supermarket};
use posebench_core::Split::ZeroShot;
use posebench_core::SymmetryGroup;

/// Both parts' canonical frame.
pub(super) const PART_FRAME: &str =
    "panel in x-y, y up; +z front (the handle side); a door's hinge along its +x edge";

pub use posebench_core::articulated::{
    DOOR_HANDLE_INSET_M, DOOR_THICKNESS_M, DRAWER_FRONT_THICKNESS_M, HANDLE_BAR_M, HANDLE_DEPTH_M,
};

/// The categories' names, in [`PartKind`] order.
pub const PART_CATEGORIES: [&str; 3] = ["drawer_front", "cabinet_door", "fridge_door"];

/// Which part.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PartKind {
    /// `drawer_front`.
    DrawerFront = 0,
    /// `cabinet_door`.
    CabinetDoor = 1,
    /// `fridge_door`: a reach-in cooler's door (a supermarket's), hinged as a cabinet door is.
    FridgeDoor = 2,
}

/// A panel of `w × h × t` with its back face at z = 0, and a bar handle standing off its front:
/// along x when `horizontal` (centred), else along y with its centre line at `x = bar_x`.
fn panel_with_handle(w: f32, h: f32, t: f32, len: f32, horizontal: bool, bar_x: f32, bar_y: f32) -> Shape {
    let bar = HANDLE_BAR_M as f32 / 2.0;
    let post_len = HANDLE_DEPTH_M as f32 - 2.0 * bar;
    let mut s = cuboid([w / 2.0, h / 2.0, t / 2.0], [0.0, 0.0, t / 2.0]);
    let zb = t + post_len + bar;
    let zp = t + post_len / 2.0;
    if horizontal {
        s.add(cuboid([len / 2.0, bar, bar], [bar_x, bar_y, zb]));
        for sx in [-1.0f32, 1.0] {
            s.add(cuboid([bar, bar, post_len / 2.0], [bar_x + sx * (len / 2.0 - bar), bar_y, zp]));
        }
    } else {
        s.add(cuboid([bar, len / 2.0, bar], [bar_x, bar_y, zb]));
        for sy in [-1.0f32, 1.0] {
            s.add(cuboid([bar, bar, post_len / 2.0], [bar_x, bar_y + sy * (len / 2.0 - bar), zp]));
        }
    }
    s
}

/// A door's panel (`w × h`, [`DOOR_THICKNESS_M`] thick) with a vertical bar of `len` centred at
/// height `bar_y`, [`DOOR_HANDLE_INSET_M`] in from the free (−x) edge: a cabinet's and a cooler's.
fn door_panel(w: f32, h: f32, len: f32, bar_y: f32) -> Shape {
    let x = -w / 2.0 + DOOR_HANDLE_INSET_M as f32;
    panel_with_handle(w, h, DOOR_THICKNESS_M as f32, len, false, x, bar_y)
}

pub(super) fn categories() -> Vec<Category> {
    vec![
        Category {
            name: "drawer_front",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::None,
            frame: PART_FRAME,
            density_kg_m3: 650.0,
            friction: 0.6,
            restitution: 0.1,
            colors: rgb![0.55,0.4,0.25; 0.9,0.9,0.88; 0.3,0.35,0.4; 0.7,0.55,0.35],
            // 42–55 cm wide, 13–20 cm high; a bar handle of 10–20 cm centred on the front.
            build: |r| {
                let (w, h) = (r.rangef(0.42, 0.55), r.rangef(0.13, 0.2));
                let len = r.rangef(0.1, 0.2);
                panel_with_handle(w, h, DRAWER_FRONT_THICKNESS_M as f32, len, true, 0.0, 0.0)
            },
        },
        Category {
            name: "cabinet_door",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::None,
            frame: PART_FRAME,
            density_kg_m3: 650.0,
            friction: 0.6,
            restitution: 0.1,
            colors: rgb![0.55,0.4,0.25; 0.9,0.9,0.88; 0.3,0.35,0.4; 0.75,0.2,0.2],
            // 42–57 cm wide, 60–78 cm high; a vertical bar of 12–25 cm near the free (−x) edge,
            // in the upper part of the door (a base cabinet's).
            build: |r| {
                let (w, h) = (r.rangef(0.42, 0.57), r.rangef(0.6, 0.78));
                let len = r.rangef(0.12, 0.25);
                let y = r.rangef(0.0, h / 2.0 - len / 2.0 - 0.04);
                door_panel(w, h, len, y)
            },
        },
        Category {
            name: "fridge_door",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::None,
            frame: PART_FRAME,
            // A framed, insulated door of a reach-in cooler (the renderer draws no glass: an
            // opaque door).
            density_kg_m3: 700.0,
            friction: 0.6,
            restitution: 0.1,
            colors: rgb![0.92,0.92,0.9; 0.7,0.72,0.75; 0.15,0.15,0.17; 0.85,0.1,0.1],
            // 50–65 cm wide, 1.1–1.4 m high; a long vertical bar of 30–45 cm near the free (−x)
            // edge, about mid-height.
            build: |r| {
                let (w, h) = (r.rangef(0.5, 0.65), r.rangef(1.1, 1.4));
                let len = r.rangef(0.3, 0.45);
                door_panel(w, h, len, r.rangef(-0.05, 0.1))
            },
        },
    ]
}

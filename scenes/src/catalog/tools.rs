//! Thin and elongated categories — cutlery, kitchen and hand tools, pens, a phone, a cutting board:
//! the shapes the OMNI-PoseX paper names as its failure cases, in both splits (the train ones are
//! the relatives a model learns thin things from; each split matches the shared asset pack's split
//! of the same category name).
//!
//! Canonical frame of every flat or elongated category here (the asset pack's convention for the
//! same categories): **y is the thin axis, up as the object lies on a table; z is the long axis**
//! (+z towards the working end: tines, blade, head, tip); x the width. The wrench is the one
//! exception, as in the pack: long axis x. Symmetries are geometric (Omni6DPose): the round tools
//! (pen, marker, screwdriver) are `z-cone` (any rotation about their axis, no flip: the tip is not
//! the end), the wrench is `x-flip` (two jaws of different sizes, a flat bar), pliers and the
//! cutting board `z-flip`, the whisk (two wire loops at 90°) `z-square-pyramid`, the sponge `box`,
//! the rest `none`.
//!
//! The pen and the marker are octagonal prisms (as many are, or carry a clip): a round one lying on
//! a table rolls for ever in rapier, which has no rolling resistance. Their symmetry stays the cone
//! of a round tool (the flats sit 8 % inside the radius).
//!
//! Builders draw most shapes in a *design frame* (long axis x, width y, thin z: the plane the tube
//! sweeps of [`crate::shapes::tube`] need) and turn it into the object frame with [`to_object`].

use super::Category;
use crate::shapes::{Shape, cuboid, extrude, lathe, lathe_shell, rot_x, rot_y, rot_z, torus_arc, tube};
use posebench_core::Axis::{X, Z};
use posebench_core::Domain::{Household, Logistics};
use posebench_core::Split::{Train, ZeroShot};
use posebench_core::SymmetryGroup;
use std::f32::consts::{FRAC_PI_2, TAU};

const FLAT_FRAME: &str = "y up (thin axis, as it lies); +z long axis towards the working end; x width";
const ROUND_TOOL_FRAME: &str = "axis of revolution along z, tip at +z; y up as it lies (any roll)";

/// Design frame (long x, width y, thin z) to object frame (long z, width x, thin y): a proper
/// rotation (cyclic permutation of the axes).
fn to_object(s: Shape) -> Shape {
    s.map(|p| [p[1], p[2], p[0]])
}

/// A solid of revolution about y turned so that its axis is z (profile bottom → −z).
fn lathe_z(profile: &[(f32, f32)], segments: usize) -> Shape {
    lathe(profile, segments, true).map(|p| rot_x(p, FRAC_PI_2))
}

/// The thin and elongated categories.
pub(super) fn categories() -> Vec<Category> {
    vec![
        // ---------------- train: the relatives ----------------
        Category {
            name: "fork",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::None,
            frame: FLAT_FRAME,
            density_kg_m3: 4000.0,
            friction: 0.4,
            restitution: 0.1,
            colors: rgb![0.75,0.75,0.78; 0.6,0.6,0.62; 0.85,0.8,0.6],
            build: |r| {
                let l = r.rangef(0.17, 0.21);
                let wh = r.rangef(0.005, 0.008);
                let mut s = cuboid([0.3 * l, wh, 0.0015], [-0.2 * l, 0.0, 0.0]);
                s.add(cuboid([0.05 * l, 0.004, 0.0015], [0.15 * l, 0.0, 0.001]));
                s.add(cuboid([0.01, 0.011, 0.0015], [0.2 * l + 0.01, 0.0, 0.003]));
                let lt = 0.15 * l - 0.01;
                for y in [-0.0095f32, -0.0032, 0.0032, 0.0095] {
                    s.add(cuboid([lt, 0.0012, 0.0013], [0.5 * l - lt, y, 0.005]));
                }
                to_object(s)
            },
        },
        Category {
            name: "knife",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::None,
            frame: FLAT_FRAME,
            density_kg_m3: 3500.0,
            friction: 0.4,
            restitution: 0.1,
            colors: rgb![0.75,0.75,0.78; 0.1,0.1,0.1; 0.45,0.3,0.2],
            build: |r| {
                let l = r.rangef(0.19, 0.25);
                let bh = r.rangef(0.008, 0.012);
                let mut s = cuboid([0.225 * l, 0.009, 0.005], [-0.275 * l, 0.0, 0.0]);
                let blade = [(-0.05 * l, -bh), (0.42 * l, -bh), (0.5 * l, 0.3 * bh), (-0.05 * l, bh)];
                s.add(extrude(&blade, 0.002));
                to_object(s)
            },
        },
        Category {
            name: "spoon",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::None,
            frame: FLAT_FRAME,
            density_kg_m3: 3000.0,
            friction: 0.4,
            restitution: 0.1,
            colors: rgb![0.75,0.75,0.78; 0.6,0.6,0.62; 0.9,0.9,0.88],
            build: |r| {
                let l = r.rangef(0.15, 0.2);
                let (br, bd) = (r.rangef(0.017, 0.022), r.rangef(0.007, 0.011));
                let stretch = r.rangef(1.3, 1.6);
                let mut s = cuboid([0.3 * l, 0.0055, 0.0015], [-0.2 * l, 0.0, 0.0]);
                let prof: Vec<(f32, f32)> = (0..=6)
                    .map(|i| {
                        let t = FRAC_PI_2 * i as f32 / 6.0;
                        (br * t.sin(), -bd * t.cos())
                    })
                    .chain([(0.0, 0.0)])
                    .collect();
                let bowl = lathe(&prof, 20, true)
                    .map(|p| rot_x(p, FRAC_PI_2))
                    .scale([stretch, 1.0, 1.0])
                    .translate([0.5 * l - br * stretch, 0.0, 0.0015]);
                s.add(bowl);
                to_object(s)
            },
        },
        Category {
            name: "spatula",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::None,
            frame: FLAT_FRAME,
            density_kg_m3: 1100.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.1,0.1,0.1; 0.8,0.2,0.2; 0.9,0.9,0.9; 0.2,0.5,0.8],
            build: |r| {
                let l = r.rangef(0.26, 0.32);
                let w = r.rangef(0.05, 0.075);
                let mut s = cuboid([0.3 * l, 0.008, 0.006], [-0.2 * l, 0.0, 0.0]);
                s.add(cuboid([0.2 * l, w / 2.0, 0.0015], [0.3 * l, 0.0, -0.004]));
                to_object(s)
            },
        },
        Category {
            name: "wrench",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::Flip(X),
            frame: "y up (flat, as it lies); long axis x, larger jaw at +x; z width",
            density_kg_m3: 7800.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.7,0.7,0.72; 0.55,0.55,0.58],
            build: |r| {
                let l = r.rangef(0.14, 0.25);
                let (j1, t) = (r.rangef(0.012, 0.02), r.rangef(0.003, 0.0045));
                let j2 = j1 * r.rangef(0.7, 0.85);
                let mut s = cuboid([0.4 * l, 0.006, t], [0.0; 3]);
                for (sign, j) in [(1.0f32, j1), (-1.0, j2)] {
                    let x0 = sign * 0.4 * l;
                    s.add(cuboid([0.004, j / 2.0 + 0.007, t], [x0 + sign * 0.004, 0.0, 0.0]));
                    for side in [-1.0f32, 1.0] {
                        s.add(cuboid(
                            [0.011, 0.0035, t],
                            [x0 + sign * 0.019, side * (j / 2.0 + 0.0035), 0.0],
                        ));
                    }
                }
                s.map(|p| [p[0], p[2], -p[1]])
            },
        },
        Category {
            name: "pen",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::Cone(Z),
            frame: ROUND_TOOL_FRAME,
            density_kg_m3: 1100.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.1,0.2,0.7; 0.1,0.1,0.1; 0.8,0.1,0.1; 0.9,0.9,0.9],
            build: |r| {
                let (rad, len) = (r.rangef(0.004, 0.0055), r.rangef(0.13, 0.15));
                let prof = [
                    (0.0, 0.0),
                    (rad * 0.8, 0.006),
                    (rad * 0.8, 0.012),
                    (rad, 0.02),
                    (rad, len - 0.004),
                    (rad * 0.7, len),
                    (0.0, len),
                ];
                // Tip at +z: the profile starts at the cap end.
                let prof: Vec<(f32, f32)> = prof.iter().rev().map(|&(q, y)| (q, len - y)).collect();
                lathe_z(&prof, 8)
            },
        },
        Category {
            name: "cutting_board",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::Flip(Z),
            frame: "y up (flat); +z towards the handle; x width",
            density_kg_m3: 700.0,
            friction: 0.6,
            restitution: 0.1,
            colors: rgb![0.7,0.5,0.3; 0.55,0.38,0.22; 0.95,0.95,0.93; 0.3,0.6,0.3],
            build: |r| {
                let (w, l, t) = (r.rangef(0.18, 0.26), r.rangef(0.24, 0.28), r.rangef(0.012, 0.02));
                let mut s = cuboid([w / 2.0, t / 2.0, l / 2.0], [0.0; 3]);
                s.add(cuboid([w * 0.15, t / 2.0, 0.02], [0.0, 0.0, l / 2.0 + 0.02]));
                s
            },
        },
        Category {
            name: "hammer",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::None,
            frame: "y up (lying on its side); +z towards the head; striking face towards +x",
            density_kg_m3: 2500.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.6,0.4,0.25; 0.1,0.1,0.1; 0.8,0.3,0.1],
            build: |r| {
                let l = r.rangef(0.25, 0.32);
                let (hw, ht) = (r.rangef(0.1, 0.13), r.rangef(0.022, 0.03));
                let mut s = cuboid([0.5 * l - 0.012, 0.013, ht / 2.0 * 0.8], [-0.012, 0.0, 0.0]);
                s.add(cuboid([0.012, hw / 2.0, ht / 2.0], [0.5 * l - 0.012, -0.01, 0.0]));
                s.add(cuboid([0.014, 0.008, ht / 2.0], [0.5 * l - 0.012, hw / 2.0 - 0.002, 0.0]));
                to_object(s)
            },
        },
        Category {
            name: "sponge",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::Box,
            frame: "y up (thin axis, scrub layer up); long axis z",
            density_kg_m3: 60.0,
            friction: 0.9,
            restitution: 0.05,
            colors: rgb![0.95,0.85,0.2; 0.3,0.6,0.3; 0.2,0.5,0.9; 0.9,0.4,0.6],
            build: |r| {
                let (w, t, l) = (r.rangef(0.06, 0.075), r.rangef(0.025, 0.045), r.rangef(0.09, 0.12));
                let mut s = cuboid([w / 2.0, t * 0.35, l / 2.0], [0.0, -t * 0.15, 0.0]);
                s.add(cuboid([w / 2.0, t * 0.15, l / 2.0], [0.0, t * 0.35, 0.0]));
                s
            },
        },
        // ---------------- zero-shot: the failure cases ----------------
        Category {
            name: "screwdriver",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(Z),
            frame: ROUND_TOOL_FRAME,
            density_kg_m3: 1500.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.8,0.1,0.1; 0.9,0.7,0.1; 0.1,0.3,0.7; 0.1,0.1,0.1],
            build: |r| {
                let (hr, hl) = (r.rangef(0.011, 0.016), r.rangef(0.08, 0.1));
                let (sr, sl) = (r.rangef(0.0025, 0.0035), r.rangef(0.07, 0.12));
                let prof = [
                    (0.0, 0.0),
                    (hr * 0.8, 0.0),
                    (hr, 0.01),
                    (hr, hl * 0.75),
                    (hr * 0.55, hl),
                    (sr, hl + 0.003),
                    (sr, hl + sl - 0.006),
                    (sr * 0.4, hl + sl),
                    (0.0, hl + sl),
                ];
                lathe_z(&prof, 14)
            },
        },
        Category {
            name: "marker",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(Z),
            frame: ROUND_TOOL_FRAME,
            density_kg_m3: 900.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.1,0.1,0.1; 0.8,0.1,0.1; 0.1,0.5,0.2; 0.1,0.2,0.8; 0.95,0.8,0.1],
            build: |r| {
                let (rad, len) = (r.rangef(0.007, 0.0095), r.rangef(0.115, 0.14));
                let prof = [
                    (0.0, 0.0),
                    (rad * 0.9, 0.0),
                    (rad, 0.004),
                    (rad, len - 0.008),
                    (rad * 0.6, len),
                    (0.0, len),
                ];
                lathe_z(&prof, 8)
            },
        },
        Category {
            name: "phone",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::None,
            frame: "y up (screen up); +z towards the top edge; camera bump on the back (−y) at +x",
            density_kg_m3: 2300.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.05,0.05,0.06; 0.85,0.85,0.87; 0.3,0.4,0.6; 0.7,0.55,0.5],
            build: |r| {
                let (w, t, l) = (r.rangef(0.064, 0.078), r.rangef(0.0075, 0.0095), r.rangef(0.138, 0.165));
                let mut s = cuboid([w / 2.0, t / 2.0, l / 2.0], [0.0; 3]);
                s.add(cuboid([0.013, 0.0008, 0.013], [w / 2.0 - 0.02, -t / 2.0 - 0.0008, l / 2.0 - 0.024]));
                s
            },
        },
        Category {
            name: "pliers",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::Flip(Z),
            frame: FLAT_FRAME,
            density_kg_m3: 5000.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.8,0.15,0.1; 0.1,0.3,0.7; 0.9,0.6,0.1],
            build: |r| {
                let (hl, spread, jl) = (r.rangef(0.09, 0.12), r.rangef(0.018, 0.03), r.rangef(0.035, 0.05));
                let mut s = cuboid([0.009, 0.009, 0.0045], [0.0; 3]);
                for side in [-1.0f32, 1.0] {
                    let grip = [
                        [0.0, side * 0.004, 0.0],
                        [-hl * 0.4, side * spread * 0.7, 0.0],
                        [-hl, side * spread, 0.0],
                    ];
                    s.add(tube(&grip, |t| 0.0045 + 0.0015 * t, 8));
                    let jaw = [[0.0, side * 0.0035, 0.0], [jl, side * 0.0012, 0.0]];
                    s.add(tube(&jaw, |t| 0.0042 - 0.0022 * t, 8));
                }
                to_object(s)
            },
        },
        Category {
            name: "ladle",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::None,
            frame: "y up (bowl opening up); +z along the handle, which rises from the rim",
            density_kg_m3: 2500.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.75,0.75,0.78; 0.1,0.1,0.1; 0.8,0.3,0.2],
            build: |r| {
                let (br, bh) = (r.rangef(0.038, 0.05), r.rangef(0.03, 0.042));
                let (reach, rise) = (r.rangef(0.19, 0.23), r.rangef(0.07, 0.1));
                let mut s =
                    lathe_shell(&[(br * 0.55, 0.0), (br * 0.9, bh * 0.55), (br, bh)], 0.002, 0.003, 24, 8);
                let handle = [
                    [br * 0.95, bh * 0.95, 0.0],
                    [br + 0.03, bh + rise * 0.45, 0.0],
                    [br + reach * 0.6, bh + rise * 0.85, 0.0],
                    [br + reach, bh + rise, 0.0],
                ];
                s.add(tube(&handle, |t| 0.004 + 0.002 * t, 8));
                s.map(|p| rot_y(p, -FRAC_PI_2))
            },
        },
        Category {
            name: "whisk",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::SquarePyramid(Z),
            frame: "axis along z, loops at +z; y up as it lies (any quarter turn)",
            density_kg_m3: 1500.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.75,0.75,0.78; 0.1,0.1,0.1; 0.8,0.2,0.2],
            build: |r| {
                let (hr, hl) = (r.rangef(0.01, 0.014), r.rangef(0.1, 0.12));
                let (lr, ll) = (r.rangef(0.025, 0.035), r.rangef(0.14, 0.17));
                let handle = [(0.0, 0.0), (hr, 0.0), (hr, hl * 0.9), (hr * 0.5, hl), (0.0, hl)];
                let mut s = lathe(&handle, 16, true).translate([0.0, -hl, 0.0]).map(|p| rot_z(p, -FRAC_PI_2));
                let stretch = ll / (2.0 * lr);
                let a_loop = torus_arc([0.0; 3], lr, 0.0012, 0.0, TAU, 12)
                    .scale([stretch, 1.0, 1.0])
                    .translate([ll / 2.0 - 0.01, 0.0, 0.0]);
                s.add(a_loop.clone());
                s.add(a_loop.map(|p| rot_x(p, FRAC_PI_2)));
                to_object(s)
            },
        },
        Category {
            name: "scissors",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::None,
            frame: FLAT_FRAME,
            density_kg_m3: 3000.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.1,0.1,0.1; 0.8,0.15,0.15; 0.2,0.4,0.8; 0.95,0.6,0.1],
            build: |r| {
                let (bl, ring) = (r.rangef(0.08, 0.11), r.rangef(0.012, 0.017));
                let open = r.rangef(0.03, 0.12);
                let mut s = Shape::default();
                for (side, z) in [(1.0f32, 0.0012f32), (-1.0, -0.0012)] {
                    let blade = [(-0.01, -0.0045), (bl, -0.001), (bl - 0.004, 0.0035), (-0.01, 0.0045)];
                    s.add(extrude(&blade, 0.002).map(|p| rot_z(p, side * open)).translate([0.0, 0.0, z]));
                    let c = [-0.03 - ring, side * (ring + 0.004), 0.0];
                    s.add(torus_arc(c, ring, 0.0032, 0.0, TAU, 8));
                    let shank = [[0.0, side * 0.002, 0.0], [c[0] + ring * 0.8, c[1] * 0.8, 0.0]];
                    s.add(tube(&shank, |_| 0.003, 8));
                }
                to_object(s)
            },
        },
        Category {
            name: "box_cutter",
            domain: Logistics,
            split: ZeroShot,
            symmetry: SymmetryGroup::None,
            frame: "y up (lying on its side); +z towards the blade",
            density_kg_m3: 1500.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.95,0.75,0.1; 0.1,0.1,0.1; 0.2,0.4,0.8],
            build: |r| {
                let (l, w, t) = (r.rangef(0.13, 0.17), r.rangef(0.018, 0.026), r.rangef(0.012, 0.017));
                let (h, hw) = (l / 2.0, w / 2.0);
                let body = [(-h, -hw), (h - 0.015, -hw), (h, -hw * 0.4), (h, hw), (-h, hw)];
                let mut s = extrude(&body, t);
                s.add(extrude(&[(h, -hw * 0.3), (h + 0.014, hw * 0.1), (h, hw * 0.7)], 0.0008));
                to_object(s)
            },
        },
    ]
}

//! Logistics: parcels, totes, mailers, tape and what goes in a box.

use super::category::{BOX_FRAME, Category, ROUND_FRAME};
use crate::shapes::{Shape, cuboid, lathe, open_box};
use posebench_core::Axis;
use posebench_core::Domain::Logistics;
use posebench_core::Split::{Train, ZeroShot};
use posebench_core::SymmetryGroup;
use std::f32::consts::PI;

pub(super) fn categories() -> Vec<Category> {
    let y = Axis::Y;
    vec![
        Category {
            name: "shipping_box",
            domain: Logistics,
            split: ZeroShot,
            symmetry: SymmetryGroup::Box,
            frame: BOX_FRAME,
            density_kg_m3: 200.0,
            friction: 0.6,
            restitution: 0.05,
            colors: rgb![0.65,0.5,0.32; 0.7,0.55,0.35; 0.9,0.9,0.88],
            build: |r| cuboid([r.rangef(0.08, 0.2), r.rangef(0.06, 0.15), r.rangef(0.06, 0.15)], [0.0; 3]),
        },
        Category {
            name: "tote",
            domain: Logistics,
            split: ZeroShot,
            symmetry: SymmetryGroup::Flip(y),
            frame: "y up (open top); long side x",
            density_kg_m3: 950.0,
            friction: 0.5,
            restitution: 0.05,
            colors: rgb![0.1,0.3,0.7; 0.8,0.2,0.1; 0.3,0.3,0.3],
            build: |r| open_box(r.rangef(0.18, 0.25), r.rangef(0.08, 0.12), r.rangef(0.13, 0.17), 0.006),
        },
        Category {
            name: "crate",
            domain: Logistics,
            split: ZeroShot,
            symmetry: SymmetryGroup::Flip(y),
            frame: "y up (open top); slats along x",
            density_kg_m3: 600.0,
            friction: 0.6,
            restitution: 0.05,
            colors: rgb![0.75,0.6,0.4; 0.2,0.5,0.3],
            build: |r| {
                let (l, h, w) = (r.rangef(0.16, 0.22), r.rangef(0.08, 0.12), r.rangef(0.12, 0.16));
                let mut s = cuboid([l, 0.006, w], [0.0, -h + 0.006, 0.0]);
                for level in [0.3f32, 0.8] {
                    for zs in [-1.0f32, 1.0] {
                        s.add(cuboid([l, h * 0.18, 0.006], [0.0, -h + 2.0 * h * level, zs * (w - 0.006)]));
                    }
                    for xs in [-1.0f32, 1.0] {
                        s.add(cuboid([0.006, h * 0.18, w], [xs * (l - 0.006), -h + 2.0 * h * level, 0.0]));
                    }
                }
                for xs in [-1.0f32, 1.0] {
                    for zs in [-1.0f32, 1.0] {
                        s.add(cuboid([0.012, h, 0.012], [xs * (l - 0.012), 0.0, zs * (w - 0.012)]));
                    }
                }
                s
            },
        },
        Category {
            name: "pallet",
            domain: Logistics,
            split: ZeroShot,
            symmetry: SymmetryGroup::Flip(y),
            frame: "y up (deck up); stringers along x",
            density_kg_m3: 500.0,
            friction: 0.7,
            restitution: 0.05,
            colors: rgb![0.75,0.6,0.4; 0.6,0.45,0.3],
            build: |r| {
                // A toy-size pallet (a display riser), so a gripper can handle it.
                let (l, w) = (r.rangef(0.14, 0.2), r.rangef(0.1, 0.14));
                let mut s = Shape::default();
                for i in 0..5 {
                    let z = -w + (i as f32 + 0.5) * (2.0 * w / 5.0);
                    s.add(cuboid([l, 0.004, w / 7.0], [0.0, 0.02, z]));
                }
                for zs in [-1.0f32, 0.0, 1.0] {
                    s.add(cuboid([l, 0.012, 0.01], [0.0, 0.004, zs * (w - 0.01)]));
                }
                for zs in [-1.0f32, 1.0] {
                    s.add(cuboid([l, 0.004, w / 7.0], [0.0, -0.012, zs * (w - w / 7.0)]));
                }
                s
            },
        },
        Category {
            name: "drum",
            domain: Logistics,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cylinder(y),
            frame: ROUND_FRAME,
            density_kg_m3: 900.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.1,0.3,0.7; 0.7,0.1,0.1; 0.2,0.2,0.2],
            build: |r| {
                let (rad, h) = (r.rangef(0.05, 0.07), r.rangef(0.12, 0.17));
                let rib = rad * 1.04;
                lathe(
                    &[
                        (0.0, 0.0),
                        (rad, 0.0),
                        (rad, h * 0.3),
                        (rib, h * 0.32),
                        (rad, h * 0.34),
                        (rad, h * 0.66),
                        (rib, h * 0.68),
                        (rad, h * 0.7),
                        (rad, h),
                        (0.0, h),
                    ],
                    32,
                    true,
                )
            },
        },
        Category {
            name: "tape_roll",
            domain: Logistics,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cylinder(y),
            frame: ROUND_FRAME,
            density_kg_m3: 900.0,
            friction: 0.8,
            restitution: 0.1,
            colors: rgb![0.75,0.6,0.35; 0.9,0.9,0.9; 0.2,0.2,0.2],
            build: |r| {
                let (ro, ri, h) = (r.rangef(0.045, 0.055), r.rangef(0.035, 0.038), r.rangef(0.045, 0.05));
                let mut s = lathe(&[(ri, 0.0), (ro, 0.0), (ro, h), (ri, h), (ri, 0.0)], 36, false);
                for k in 0..8 {
                    let (a0, a1) = (2.0 * PI * k as f32 / 8.0, 2.0 * PI * (k + 1) as f32 / 8.0);
                    let mut pts = Vec::new();
                    for a in [a0, a1] {
                        for rr in [ri, ro] {
                            for y in [0.0, h] {
                                pts.push([rr * a.cos(), y, -rr * a.sin()]);
                            }
                        }
                    }
                    s.parts.push(pts);
                }
                s
            },
        },
        Category {
            name: "padded_envelope",
            domain: Logistics,
            split: ZeroShot,
            symmetry: SymmetryGroup::Box,
            frame: "flat: thin axis y; long side x",
            density_kg_m3: 300.0,
            friction: 0.7,
            restitution: 0.02,
            colors: rgb![0.9,0.85,0.6; 0.95,0.95,0.95],
            build: |r| {
                let (l, w, t) = (r.rangef(0.11, 0.16), r.rangef(0.08, 0.11), r.rangef(0.006, 0.012));
                let mut s = cuboid([l, t, w], [0.0; 3]);
                s.add(cuboid([l * 0.95, t * 1.3, w * 0.9], [0.0; 3]));
                s
            },
        },
        Category {
            name: "parcel_tube",
            domain: Logistics,
            split: Train,
            symmetry: SymmetryGroup::Cylinder(y),
            frame: ROUND_FRAME,
            density_kg_m3: 300.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.7,0.55,0.35; 0.9,0.9,0.9],
            build: |r| {
                let (rad, h) = (r.rangef(0.03, 0.04), r.rangef(0.2, 0.3));
                let cap = rad * 1.08;
                lathe(
                    &[
                        (0.0, 0.0),
                        (cap, 0.0),
                        (cap, 0.015),
                        (rad, 0.015),
                        (rad, h - 0.015),
                        (cap, h - 0.015),
                        (cap, h),
                        (0.0, h),
                    ],
                    28,
                    true,
                )
            },
        },
        Category {
            name: "jerrycan",
            domain: Logistics,
            split: Train,
            symmetry: SymmetryGroup::None,
            frame: "y up; spout at +x; flat faces ±z",
            density_kg_m3: 900.0,
            friction: 0.6,
            restitution: 0.05,
            colors: rgb![0.1,0.5,0.2; 0.8,0.1,0.1; 0.2,0.2,0.2],
            build: |r| {
                let (l, h, w) = (r.rangef(0.1, 0.13), r.rangef(0.13, 0.17), r.rangef(0.04, 0.055));
                let mut s = cuboid([l, h, w], [0.0; 3]);
                s.add(cuboid([l * 0.5, 0.012, 0.01], [-l * 0.2, h + 0.025, 0.0]));
                s.add(cuboid([0.01, 0.014, 0.01], [-l * 0.65, h + 0.012, 0.0]));
                s.add(cuboid([0.01, 0.014, 0.01], [l * 0.25, h + 0.012, 0.0]));
                s.add(
                    lathe(&[(0.0, h), (0.015, h), (0.015, h + 0.03), (0.0, h + 0.03)], 16, true).translate([
                        l * 0.75,
                        0.0,
                        0.0,
                    ]),
                );
                s
            },
        },
        Category {
            name: "gas_cylinder",
            domain: Logistics,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 1500.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.7,0.1,0.1; 0.2,0.4,0.8; 0.8,0.8,0.8],
            build: |r| {
                let (rad, h) = (r.rangef(0.04, 0.055), r.rangef(0.18, 0.26));
                let mut prof = vec![(0.0, 0.0), (rad, 0.0), (rad, h * 0.75)];
                for i in 1..=4 {
                    let t = i as f32 / 4.0 * PI / 2.0;
                    prof.push((rad * t.cos().max(0.3), h * 0.75 + rad * 0.8 * t.sin()));
                }
                let top = h * 0.75 + rad * 0.8;
                prof.extend([(0.01, top), (0.01, top + 0.03), (0.0, top + 0.03)]);
                lathe(&prof, 28, true)
            },
        },
    ]
}

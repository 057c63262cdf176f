//! Household tables and counters: kitchenware, ceramics, bottles, toys, ….

use super::category::{Category, HANDLE_FRAME, ROUND_FRAME};
use crate::shapes::{cuboid, lathe, lathe_shell, torus_arc, tube};
use posebench_core::Axis;
use posebench_core::Domain::Household;
use posebench_core::Split::{Train, ZeroShot};
use posebench_core::SymmetryGroup;
use std::f32::consts::PI;

pub(super) fn categories() -> Vec<Category> {
    let y = Axis::Y;
    vec![
        Category {
            name: "mug",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::None,
            frame: HANDLE_FRAME,
            density_kg_m3: 2300.0,
            friction: 0.6,
            restitution: 0.1,
            colors: rgb![0.95,0.95,0.95; 0.2,0.3,0.6; 0.8,0.2,0.2; 0.3,0.6,0.4],
            build: |r| {
                let (rad, h) = (r.rangef(0.036, 0.045), r.rangef(0.08, 0.105));
                let mut s = lathe_shell(&[(rad * 0.92, 0.0), (rad, 0.01), (rad, h)], 0.005, 0.008, 32, 8);
                s.add(torus_arc([rad + 0.003, h * 0.5, 0.0], h * 0.28, 0.007, -PI / 2.0, PI / 2.0, 4));
                s
            },
        },
        Category {
            name: "bowl",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 2300.0,
            friction: 0.6,
            restitution: 0.1,
            colors: rgb![0.95,0.95,0.9; 0.6,0.3,0.2; 0.3,0.5,0.7],
            build: |r| {
                let (rad, h) = (r.rangef(0.06, 0.09), r.rangef(0.045, 0.07));
                let prof: Vec<(f32, f32)> = (0..=6)
                    .map(|i| {
                        let t = i as f32 / 6.0;
                        (rad * (0.45 + 0.55 * (t * PI / 2.0).sin()), h * t)
                    })
                    .collect();
                lathe_shell(&prof, 0.005, 0.006, 36, 10)
            },
        },
        Category {
            name: "plate",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 2300.0,
            friction: 0.6,
            restitution: 0.1,
            colors: rgb![0.95,0.95,0.95; 0.85,0.8,0.7; 0.3,0.4,0.6],
            build: |r| {
                let (rad, h) = (r.rangef(0.09, 0.13), r.rangef(0.014, 0.022));
                lathe(
                    &[
                        (0.0, 0.0),
                        (rad * 0.6, 0.0),
                        (rad * 0.65, h * 0.4),
                        (rad, h),
                        (rad * 0.98, h),
                        (0.0, h * 0.45),
                    ],
                    40,
                    true,
                )
            },
        },
        Category {
            name: "cup",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 800.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.95,0.95,0.95; 0.8,0.6,0.4; 0.4,0.6,0.8],
            build: |r| {
                let (rb, rt, h) = (r.rangef(0.025, 0.03), r.rangef(0.035, 0.045), r.rangef(0.08, 0.11));
                lathe_shell(&[(rb, 0.0), (rt, h)], 0.003, 0.006, 32, 8)
            },
        },
        Category {
            name: "teapot",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::None,
            frame: "y up; spout towards +x, handle towards −x",
            density_kg_m3: 900.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.95,0.95,0.95; 0.6,0.2,0.2; 0.2,0.4,0.5],
            build: |r| {
                let (rad, h) = (r.rangef(0.06, 0.08), r.rangef(0.1, 0.14));
                let prof: Vec<(f32, f32)> = (0..=8)
                    .map(|i| {
                        let t = i as f32 / 8.0;
                        (rad * (0.7 + 0.3 * (t * PI).sin()), h * 0.85 * t)
                    })
                    .collect();
                let mut s = lathe(&prof, 32, true);
                s.add(lathe(&[(rad * 0.5, h * 0.85), (rad * 0.35, h * 0.95), (0.01, h), (0.0, h)], 24, true));
                s.add(tube(
                    &[[rad * 0.85, h * 0.3, 0.0], [rad * 1.15, h * 0.5, 0.0], [rad * 1.4, h * 0.75, 0.0]],
                    |t| 0.014 - 0.006 * t,
                    10,
                ));
                s.add(torus_arc([-rad * 0.95, h * 0.45, 0.0], h * 0.25, 0.007, PI / 2.0, 3.0 * PI / 2.0, 4));
                s
            },
        },
        Category {
            name: "book",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::Box,
            frame: "y up when standing; spine faces +x; cover faces ±z",
            density_kg_m3: 700.0,
            friction: 0.6,
            restitution: 0.05,
            colors: rgb![0.6,0.1,0.1; 0.1,0.2,0.5; 0.2,0.5,0.2; 0.9,0.85,0.7],
            build: |r| cuboid([r.rangef(0.065, 0.09), r.rangef(0.1, 0.13), r.rangef(0.01, 0.025)], [0.0; 3]),
        },
        Category {
            name: "vase",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 1500.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.3,0.5,0.7; 0.8,0.4,0.2; 0.9,0.9,0.85],
            build: |r| {
                let (rad, h, neck) = (r.rangef(0.045, 0.07), r.rangef(0.16, 0.26), r.rangef(0.4, 0.6));
                let prof: Vec<(f32, f32)> = (0..=10)
                    .map(|i| {
                        let t = i as f32 / 10.0;
                        let w = 1.0 - (1.0 - neck) * (t * PI).sin().powi(2) * (t > 0.4) as i32 as f32;
                        (rad * (0.8 + 0.3 * (t * PI * 0.9).sin()) * w, h * t)
                    })
                    .collect();
                let mut p = prof;
                p.insert(0, (0.0, 0.0));
                p.push((0.0, h));
                lathe(&p, 32, true)
            },
        },
        Category {
            name: "remote",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::None,
            frame: "y up (buttons up); long axis x; IR end at +x",
            density_kg_m3: 700.0,
            friction: 0.6,
            restitution: 0.1,
            colors: rgb![0.1,0.1,0.1; 0.3,0.3,0.3; 0.8,0.8,0.8],
            build: |r| {
                let (l, w) = (r.rangef(0.07, 0.1), r.rangef(0.02, 0.025));
                let mut s = cuboid([l, 0.01, w], [0.0; 3]);
                s.add(cuboid([0.008, 0.003, 0.008], [l * 0.7, 0.012, 0.0]));
                for i in 0..4 {
                    s.add(cuboid([0.004, 0.002, w * 0.6], [-l * 0.5 + i as f32 * 0.02, 0.011, 0.0]));
                }
                s
            },
        },
        Category {
            name: "toy_block",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cube,
            frame: "axis-aligned cube",
            density_kg_m3: 650.0,
            friction: 0.6,
            restitution: 0.2,
            colors: rgb![0.9,0.2,0.2; 0.2,0.6,0.9; 0.95,0.8,0.1; 0.3,0.8,0.3],
            build: |r| {
                let a = r.rangef(0.02, 0.035);
                cuboid([a, a, a], [0.0; 3])
            },
        },
        Category {
            name: "shoe_box",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::Flip(y),
            frame: "y up (lid up); long side x",
            density_kg_m3: 150.0,
            friction: 0.6,
            restitution: 0.05,
            colors: rgb![0.9,0.5,0.1; 0.2,0.2,0.2; 0.8,0.8,0.75],
            build: |r| {
                let (l, h, w) = (r.rangef(0.14, 0.17), r.rangef(0.05, 0.065), r.rangef(0.09, 0.11));
                let mut s = cuboid([l, h, w], [0.0; 3]);
                s.add(cuboid([l + 0.004, 0.015, w + 0.004], [0.0, h - 0.013, 0.0]));
                s
            },
        },
        Category {
            name: "candle",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 900.0,
            friction: 0.6,
            restitution: 0.05,
            colors: rgb![0.95,0.95,0.9; 0.8,0.2,0.3],
            build: |r| {
                let (rad, h) = (r.rangef(0.02, 0.04), r.rangef(0.08, 0.15));
                lathe(
                    &[(0.0, 0.0), (rad, 0.0), (rad, h), (0.003, h), (0.002, h + 0.012), (0.0, h + 0.012)],
                    28,
                    true,
                )
            },
        },
        Category {
            name: "wine_glass",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 2500.0,
            friction: 0.4,
            restitution: 0.1,
            colors: rgb![0.85, 0.9, 0.95],
            build: |r| {
                let (rb, rt, h) = (r.rangef(0.03, 0.035), r.rangef(0.035, 0.045), r.rangef(0.15, 0.2));
                lathe(
                    &[
                        (0.0, 0.0),
                        (rb, 0.0),
                        (rb, 0.004),
                        (0.005, 0.01),
                        (0.004, h * 0.45),
                        (rt * 0.9, h * 0.6),
                        (rt, h * 0.8),
                        (rt * 0.9, h),
                        (0.0, h * 0.55),
                    ],
                    32,
                    true,
                )
            },
        },
        Category {
            name: "cooking_pot",
            domain: Household,
            split: ZeroShot,
            symmetry: SymmetryGroup::Flip(y),
            frame: "y up; handles along ±x",
            density_kg_m3: 2000.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.7,0.7,0.72; 0.2,0.2,0.2; 0.7,0.2,0.1],
            build: |r| {
                let (rad, h) = (r.rangef(0.08, 0.11), r.rangef(0.08, 0.12));
                let mut s = lathe_shell(&[(rad, 0.0), (rad, h)], 0.004, 0.006, 36, 10);
                for sx in [1.0f32, -1.0] {
                    s.add(cuboid([0.02, 0.006, 0.03], [sx * (rad + 0.02), h * 0.85, 0.0]));
                }
                s
            },
        },
        Category {
            name: "frying_pan",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::None,
            frame: "y up; handle towards +x",
            density_kg_m3: 2500.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.15,0.15,0.15; 0.5,0.5,0.5],
            build: |r| {
                let (rad, h) = (r.rangef(0.1, 0.13), r.rangef(0.035, 0.05));
                let mut s = lathe_shell(&[(rad * 0.8, 0.0), (rad, h)], 0.004, 0.005, 36, 10);
                s.add(cuboid([0.08, 0.006, 0.014], [rad + 0.075, h * 0.8, 0.0]));
                s
            },
        },
        Category {
            name: "salt_shaker",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 1200.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.95,0.95,0.95; 0.3,0.3,0.3],
            build: |r| {
                let (rad, h) = (r.rangef(0.016, 0.022), r.rangef(0.07, 0.1));
                lathe(
                    &[
                        (0.0, 0.0),
                        (rad, 0.0),
                        (rad * 0.85, h * 0.7),
                        (rad, h * 0.85),
                        (rad * 0.7, h),
                        (0.0, h),
                    ],
                    24,
                    true,
                )
            },
        },
        Category {
            name: "tissue_box",
            domain: Household,
            split: Train,
            symmetry: SymmetryGroup::Flip(y),
            frame: "y up (opening up); long side x",
            density_kg_m3: 120.0,
            friction: 0.6,
            restitution: 0.05,
            colors: rgb![0.5,0.7,0.9; 0.9,0.7,0.8; 0.95,0.95,0.9],
            build: |r| {
                let (l, h, w) = (r.rangef(0.1, 0.12), r.rangef(0.04, 0.06), r.rangef(0.055, 0.065));
                let mut s = cuboid([l, h, w], [0.0; 3]);
                s.add(cuboid([l * 0.3, 0.012, 0.01], [0.0, h + 0.01, 0.0]));
                s
            },
        },
    ]
}

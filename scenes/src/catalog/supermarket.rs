//! Supermarket shelves: packaged goods (boxes, cans, bottles, jars, tubs, …).

use super::category::{BOX_FRAME, Category, HANDLE_FRAME, ROUND_FRAME};
use crate::shapes::{cuboid, extrude, lathe, torus_arc, tube};
use posebench_core::Axis;
use posebench_core::Domain::Supermarket;
use posebench_core::Split::{Train, ZeroShot};
use posebench_core::SymmetryGroup;
use std::f32::consts::PI;

pub(super) fn categories() -> Vec<Category> {
    let y = Axis::Y;
    vec![
        Category {
            name: "cereal_box",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::Box,
            frame: BOX_FRAME,
            density_kg_m3: 180.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.8,0.5,0.1; 0.7,0.1,0.1; 0.2,0.4,0.8; 0.9,0.8,0.2],
            build: |r| cuboid([r.rangef(0.09, 0.15), r.rangef(0.12, 0.17), r.rangef(0.03, 0.045)], [0.0; 3]),
        },
        Category {
            name: "can",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cylinder(y),
            frame: ROUND_FRAME,
            density_kg_m3: 1050.0,
            friction: 0.4,
            restitution: 0.2,
            colors: rgb![0.8,0.1,0.1; 0.1,0.5,0.2; 0.8,0.8,0.85; 0.1,0.2,0.6],
            build: |r| {
                let (rad, h) = (r.rangef(0.026, 0.042), r.rangef(0.07, 0.125));
                lathe(
                    &[(0.0, 0.0), (rad * 0.9, 0.0), (rad, 0.006), (rad, h - 0.006), (rad * 0.9, h), (0.0, h)],
                    32,
                    true,
                )
            },
        },
        Category {
            name: "bottle",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 700.0,
            friction: 0.4,
            restitution: 0.2,
            colors: rgb![0.2,0.6,0.3; 0.6,0.8,0.9; 0.5,0.3,0.1; 0.9,0.9,0.9],
            build: |r| {
                let (rad, h, neck) = (r.rangef(0.028, 0.045), r.rangef(0.18, 0.30), r.rangef(0.011, 0.016));
                let sh = h * r.rangef(0.55, 0.7);
                lathe(
                    &[
                        (0.0, 0.0),
                        (rad, 0.0),
                        (rad, sh),
                        (rad * 0.8, sh + (h - sh) * 0.3),
                        (neck, h * 0.9),
                        (neck * 1.1, h * 0.92),
                        (neck * 1.1, h),
                        (0.0, h),
                    ],
                    32,
                    true,
                )
            },
        },
        Category {
            name: "jar",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 1100.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.9,0.6,0.2; 0.6,0.1,0.2; 0.95,0.95,0.8],
            build: |r| {
                let (rad, h) = (r.rangef(0.035, 0.05), r.rangef(0.08, 0.14));
                let lid = rad * r.rangef(0.85, 0.95);
                lathe(
                    &[
                        (0.0, 0.0),
                        (rad * 0.95, 0.0),
                        (rad, 0.01),
                        (rad, h * 0.8),
                        (lid, h * 0.86),
                        (lid, h),
                        (0.0, h),
                    ],
                    32,
                    true,
                )
            },
        },
        Category {
            name: "milk_carton",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::Flip(y),
            frame: "y up; gable ridge along x; +z front",
            density_kg_m3: 900.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.95,0.95,0.95; 0.3,0.5,0.9; 0.9,0.8,0.3],
            build: |r| {
                let (w, h) = (r.rangef(0.035, 0.05), r.rangef(0.12, 0.2));
                let roof = w * 0.8;
                let body = cuboid([w, h / 2.0, w], [0.0, h / 2.0, 0.0]);
                let gable = extrude(&[(-w, 0.0), (w, 0.0), (0.0, roof)], 2.0 * w).translate([0.0, h, 0.0]);
                let mut s = body;
                s.add(gable);
                s.add(cuboid([w, 0.008, 0.002], [0.0, h + roof + 0.006, 0.0]));
                s
            },
        },
        Category {
            name: "yoghurt_cup",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 1000.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.95,0.9,0.8; 0.9,0.5,0.6; 0.5,0.7,0.9],
            build: |r| {
                let (rb, rt, h) = (r.rangef(0.025, 0.032), r.rangef(0.034, 0.045), r.rangef(0.05, 0.09));
                lathe(
                    &[(0.0, 0.0), (rb, 0.0), (rt, h * 0.95), (rt * 1.06, h * 0.97), (rt * 1.06, h), (0.0, h)],
                    32,
                    true,
                )
            },
        },
        Category {
            name: "detergent_jug",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::None,
            frame: HANDLE_FRAME,
            density_kg_m3: 1000.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.1,0.4,0.8; 0.9,0.5,0.1; 0.2,0.7,0.3],
            build: |r| {
                let (w, h, d) = (r.rangef(0.07, 0.1), r.rangef(0.2, 0.3), r.rangef(0.05, 0.07));
                let mut s = cuboid([w, h / 2.0, d], [0.0, h / 2.0, 0.0]);
                s.add(
                    lathe(&[(0.0, h), (0.02, h), (0.02, h + 0.03), (0.0, h + 0.03)], 20, true).translate([
                        -w * 0.6,
                        0.0,
                        0.0,
                    ]),
                );
                s.add(torus_arc([w * 0.35, h, 0.0], w * 0.45, 0.012, 0.0, PI, 4));
                s
            },
        },
        Category {
            name: "apple",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 800.0,
            friction: 0.6,
            restitution: 0.2,
            colors: rgb![0.8,0.1,0.1; 0.4,0.7,0.2; 0.9,0.7,0.2],
            build: |r| {
                let rad = r.rangef(0.035, 0.045);
                let prof: Vec<(f32, f32)> = (0..=12)
                    .map(|i| {
                        let t = PI * i as f32 / 12.0;
                        let dimple = if i == 12 { 0.0 } else { 1.0 };
                        (
                            rad * t.sin() * (1.0 + 0.08 * (t * 2.0).sin()) * dimple,
                            rad * (1.0 - t.cos()) * 0.95,
                        )
                    })
                    .collect();
                lathe(&prof, 28, true)
            },
        },
        Category {
            name: "orange",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cylinder(y),
            frame: ROUND_FRAME,
            density_kg_m3: 900.0,
            friction: 0.7,
            restitution: 0.25,
            colors: rgb![0.95,0.5,0.05; 0.95,0.65,0.1],
            build: |r| {
                let (rad, squash) = (r.rangef(0.035, 0.045), r.rangef(0.88, 0.97));
                let prof: Vec<(f32, f32)> = (0..=12)
                    .map(|i| {
                        let t = PI * i as f32 / 12.0;
                        (rad * t.sin(), rad * squash * (1.0 - t.cos()))
                    })
                    .collect();
                lathe(&prof, 28, true)
            },
        },
        Category {
            name: "banana",
            domain: Supermarket,
            split: Train,
            symmetry: SymmetryGroup::None,
            frame: "y up; the curve bows towards +y; tips along ±x",
            density_kg_m3: 950.0,
            friction: 0.6,
            restitution: 0.1,
            colors: rgb![0.95,0.85,0.2; 0.8,0.8,0.2],
            build: |r| {
                let (len, bend, rad) = (r.rangef(0.16, 0.22), r.rangef(0.25, 0.45), r.rangef(0.016, 0.02));
                let path: Vec<[f32; 3]> = (0..10)
                    .map(|i| {
                        let t = i as f32 / 9.0 - 0.5;
                        [t * len, bend * len * (0.25 - t * t), 0.0]
                    })
                    .collect();
                tube(&path, |t| rad * (1.0 - (2.0 * t - 1.0).powi(4) * 0.7), 10)
            },
        },
        Category {
            name: "tuna_can",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cylinder(y),
            frame: ROUND_FRAME,
            density_kg_m3: 1100.0,
            friction: 0.4,
            restitution: 0.1,
            colors: rgb![0.7,0.7,0.75; 0.2,0.4,0.7; 0.9,0.8,0.2],
            build: |r| {
                let (rad, h) = (r.rangef(0.04, 0.05), r.rangef(0.03, 0.045));
                lathe(
                    &[
                        (0.0, 0.0),
                        (rad * 0.95, 0.0),
                        (rad, 0.004),
                        (rad, h - 0.004),
                        (rad * 0.95, h),
                        (0.0, h),
                    ],
                    32,
                    true,
                )
            },
        },
        Category {
            name: "chips_tube",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cone(y),
            frame: ROUND_FRAME,
            density_kg_m3: 250.0,
            friction: 0.4,
            restitution: 0.1,
            colors: rgb![0.8,0.1,0.1; 0.1,0.6,0.2; 0.2,0.3,0.8],
            build: |r| {
                let (rad, h) = (r.rangef(0.036, 0.04), r.rangef(0.17, 0.25));
                lathe(
                    &[
                        (0.0, 0.0),
                        (rad, 0.0),
                        (rad, h - 0.012),
                        (rad * 1.05, h - 0.01),
                        (rad * 1.05, h),
                        (0.0, h),
                    ],
                    32,
                    true,
                )
            },
        },
        Category {
            name: "spray_bottle",
            domain: Supermarket,
            split: Train,
            symmetry: SymmetryGroup::None,
            frame: "y up; nozzle points +z",
            density_kg_m3: 900.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.3,0.7,0.9; 0.9,0.3,0.5; 0.95,0.95,0.95],
            build: |r| {
                let (rad, h) = (r.rangef(0.03, 0.04), r.rangef(0.17, 0.23));
                let mut s = lathe(
                    &[
                        (0.0, 0.0),
                        (rad, 0.0),
                        (rad, h * 0.7),
                        (rad * 0.45, h * 0.8),
                        (rad * 0.45, h * 0.85),
                        (0.0, h * 0.85),
                    ],
                    28,
                    true,
                );
                s.add(cuboid([0.012, 0.02, 0.03], [0.0, h * 0.85 + 0.02, 0.015]));
                s.add(cuboid([0.006, 0.025, 0.006], [0.0, h * 0.85 - 0.01, 0.04]));
                s
            },
        },
        Category {
            name: "egg_carton",
            domain: Supermarket,
            split: Train,
            symmetry: SymmetryGroup::Box,
            frame: BOX_FRAME,
            density_kg_m3: 200.0,
            friction: 0.7,
            restitution: 0.05,
            colors: rgb![0.8,0.75,0.65; 0.6,0.65,0.7],
            build: |r| {
                let (w, d) = (r.rangef(0.13, 0.16), r.rangef(0.05, 0.055));
                let h = 0.035;
                let mut s = cuboid([w, h, d], [0.0; 3]);
                for i in 0..6 {
                    let x = -w + (i as f32 + 0.5) * (2.0 * w / 6.0);
                    for zs in [-1.0f32, 1.0] {
                        s.add(cuboid([0.01, 0.006, 0.01], [x, h + 0.006, zs * d * 0.5]));
                    }
                }
                // The lid bumps are cosmetic: one hull collides.
                s.parts = vec![s.mesh.positions_m.clone()];
                s
            },
        },
        Category {
            name: "tea_box",
            domain: Supermarket,
            split: Train,
            symmetry: SymmetryGroup::Box,
            frame: BOX_FRAME,
            density_kg_m3: 250.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.2,0.5,0.3; 0.7,0.2,0.2; 0.9,0.8,0.5],
            build: |r| {
                cuboid([r.rangef(0.06, 0.08), r.rangef(0.035, 0.05), r.rangef(0.035, 0.045)], [0.0; 3])
            },
        },
        Category {
            name: "ketchup_bottle",
            domain: Supermarket,
            split: Train,
            symmetry: SymmetryGroup::Flip(y),
            frame: "y up; flat faces ±z",
            density_kg_m3: 1100.0,
            friction: 0.5,
            restitution: 0.1,
            colors: rgb![0.8,0.1,0.05; 0.9,0.8,0.1],
            build: |r| {
                let (rad, h, flat) = (r.rangef(0.03, 0.04), r.rangef(0.16, 0.22), r.rangef(0.55, 0.75));
                lathe(
                    &[
                        (0.0, 0.0),
                        (rad, 0.0),
                        (rad, h * 0.75),
                        (rad * 0.5, h * 0.88),
                        (rad * 0.5, h),
                        (0.0, h),
                    ],
                    28,
                    true,
                )
                .scale([1.0, 1.0, flat])
            },
        },
    ]
}

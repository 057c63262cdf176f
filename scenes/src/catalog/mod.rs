//! The object catalog: 61 procedural categories over the three domains (40 zero-shot, 21 train),
//! plus any real assets loaded from manifests (see [`crate::assets`]). The thin and elongated
//! family (cutlery, tools, pens, phone, cutting board) lives in `tools`, loose produce in `produce`.
//!
//! Every category documents its canonical frame (y up; which way is front), its Omni6DPose symmetry,
//! its material and its split. A model is identified by `category#variant`; the variant number seeds
//! the category's parametric generator, so the same id always rebuilds the same mesh.

use crate::rng::Rng;
use crate::shapes::{Shape, cuboid, extrude, lathe, lathe_shell, torus_arc, tube};
use posebench_core::{Axis, Domain, Finish, Material, SymLabel, SymmetryGroup, TriMesh};
use rapier3d::prelude::SharedShape;
use serde::Serialize;
use std::collections::BTreeMap;
use std::f32::consts::PI;
use std::sync::Mutex;

/// One procedural category.
pub struct Category {
    /// Name (the open-vocabulary text).
    pub name: &'static str,
    /// The domain it is most at home in.
    pub domain: Domain,
    /// Train or zero-shot.
    pub split: posebench_core::Split,
    /// Geometric symmetry of every instance.
    pub symmetry: SymmetryGroup,
    /// The canonical frame: y is up; this says what +z (front) and +x are.
    pub frame: &'static str,
    /// Density, kg/m³ (effective, for a filled product).
    pub density_kg_m3: f32,
    /// Friction coefficient.
    pub friction: f32,
    /// Restitution.
    pub restitution: f32,
    /// Palette of base colours (linear RGB); an instance picks one and jitters it.
    pub colors: &'static [[f32; 3]],
    build: fn(&mut Rng) -> Shape,
}

/// Where a model came from.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ModelSource {
    /// A procedural category and its variant number.
    Procedural {
        /// Variant number (seeds the generator).
        variant: u64,
    },
    /// A real asset file.
    Asset {
        /// Manifest id.
        id: String,
        /// Resolved file path.
        path: String,
    },
}

/// A concrete object model: mesh in the object frame (bbox-centred, y up), collider pieces, material.
#[derive(Clone, Debug)]
pub struct ObjectModel {
    /// `category#variant` or the asset id.
    pub model_id: String,
    /// Category name.
    pub category: String,
    /// Domain.
    pub domain: Domain,
    /// Split.
    pub split: posebench_core::Split,
    /// Symmetry label.
    pub symmetry: SymLabel,
    /// Render mesh.
    pub mesh: TriMesh,
    /// Convex collider pieces; empty means "use the hull of the mesh" (assets) or a decomposition.
    pub parts: Vec<Vec<[f32; 3]>>,
    /// Whether the collider should be a convex decomposition of the mesh (concave assets).
    pub decompose: bool,
    /// Full bounding-box side lengths, metres.
    pub size_m: [f32; 3],
    /// Material.
    pub material: Material,
    /// Provenance.
    pub source: ModelSource,
}

use posebench_core::Split::{Train, ZeroShot};

macro_rules! rgb {
    ($($r:expr, $g:expr, $b:expr);* $(;)?) => { &[$([$r, $g, $b]),*] };
}

mod produce;
mod tools;

const BOX_FRAME: &str = "y up; +z front (largest face, the label); +x to the right";
const ROUND_FRAME: &str = "y up along the axis of revolution; +z front (label side, not geometric)";
const HANDLE_FRAME: &str = "y up; handle towards +x; +z front";

/// The built-in categories.
pub fn builtin_categories() -> Vec<Category> {
    use Domain::{Household, Logistics, Supermarket};
    let y = Axis::Y;
    let mut out = vec![
        // ---------------- supermarket ----------------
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
        // ---------------- household ----------------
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
        // ---------------- logistics ----------------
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
    ];
    out.extend(produce::categories());
    out.extend(tools::categories());
    out
}

/// An open-top box with thin walls (tote).
fn open_box(l: f32, h: f32, w: f32, t: f32) -> Shape {
    let mut s = cuboid([l, t, w], [0.0, -h + t, 0.0]);
    for zs in [-1.0f32, 1.0] {
        s.add(cuboid([l, h, t], [0.0, 0.0, zs * (w - t)]));
    }
    for xs in [-1.0f32, 1.0] {
        s.add(cuboid([t, h, w - 2.0 * t], [xs * (l - t), 0.0, 0.0]));
    }
    s
}

/// The catalog: procedural categories plus models from asset manifests.
pub struct Catalog {
    categories: Vec<Category>,
    assets: Vec<ObjectModel>,
    /// Colliders of asset models, built once (a convex decomposition can take a few hundred ms).
    colliders: Mutex<BTreeMap<String, SharedShape>>,
}

/// No such category or model.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("unknown category {0:?}")]
pub struct UnknownCategory(pub String);

impl Default for Catalog {
    fn default() -> Self {
        Catalog::builtin()
    }
}

impl Catalog {
    /// The built-in procedural catalog.
    pub fn builtin() -> Self {
        Catalog {
            categories: builtin_categories(),
            assets: Vec::new(),
            colliders: Mutex::new(BTreeMap::new()),
        }
    }

    /// Adds real asset models (from [`crate::assets::load_manifest`]). An asset of a procedural
    /// category's name joins that category, and takes its split and domain: a category has one split.
    /// Returns a warning for each asset whose manifest split disagreed.
    pub fn add_assets(&mut self, models: Vec<ObjectModel>) -> Vec<String> {
        let mut warnings = Vec::new();
        for mut m in models {
            if let Some(c) = self.categories.iter().find(|c| c.name == m.category) {
                if c.split != m.split {
                    warnings.push(format!(
                        "{}: category {} is {:?} in the procedural catalog; its split wins over the manifest's {:?}",
                        m.model_id, m.category, c.split, m.split
                    ));
                }
                m.split = c.split;
                m.domain = c.domain;
            }
            if m.material.finish.is_matte() {
                m.material.finish = finish_of(&m.category);
            }
            self.assets.push(m);
        }
        warnings
    }

    /// The collider of a model; asset colliders are computed once and cached.
    pub fn collider(&self, model: &ObjectModel) -> Option<SharedShape> {
        if matches!(model.source, ModelSource::Procedural { .. }) {
            return crate::generate::collider_for(model);
        }
        let mut cache = self.colliders.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(s) = cache.get(&model.model_id) {
            return Some(s.clone());
        }
        let s = crate::generate::collider_for(model)?;
        cache.insert(model.model_id.clone(), s.clone());
        Some(s)
    }

    /// The procedural categories.
    pub fn categories(&self) -> &[Category] {
        &self.categories
    }

    /// The asset models.
    pub fn assets(&self) -> &[ObjectModel] {
        &self.assets
    }

    /// All category names (procedural and asset), sorted, with domain and split.
    pub fn category_names(&self) -> Vec<(String, Domain, posebench_core::Split)> {
        let mut out: Vec<_> =
            self.categories.iter().map(|c| (c.name.to_owned(), c.domain, c.split)).collect();
        for a in &self.assets {
            if !out.iter().any(|(n, _, _)| *n == a.category) {
                out.push((a.category.clone(), a.domain, a.split));
            }
        }
        out.sort();
        out
    }

    /// The names of the categories of `split` (procedural and asset), sorted.
    pub fn categories_of(&self, split: posebench_core::Split) -> Vec<String> {
        self.category_names().into_iter().filter(|(_, _, s)| *s == split).map(|(n, _, _)| n).collect()
    }

    /// Builds the model `category#variant` (procedural) or returns an asset model of that category
    /// (the variant picks among the category's assets). Where a category has both, one variant in
    /// four is a real asset.
    pub fn model(&self, category: &str, variant: u64) -> Result<ObjectModel, UnknownCategory> {
        let of_category: Vec<&ObjectModel> = self.assets.iter().filter(|a| a.category == category).collect();
        let procedural = self.categories.iter().find(|c| c.name == category);
        match (procedural, of_category.is_empty()) {
            (Some(c), true) => Ok(build_procedural(c, variant)),
            (Some(c), false) if !variant.is_multiple_of(4) => Ok(build_procedural(c, variant)),
            (_, false) => Ok(of_category[((variant / 4) % of_category.len() as u64) as usize].clone()),
            (None, true) => Err(UnknownCategory(category.to_owned())),
        }
    }

    /// Rebuilds a model from its id (`category#variant`, or an asset's id).
    pub fn model_by_id(&self, model_id: &str) -> Result<ObjectModel, UnknownCategory> {
        if let Some(a) = self.assets.iter().find(|a| a.model_id == model_id) {
            return Ok(a.clone());
        }
        let (cat, variant) = model_id.split_once('#').ok_or_else(|| UnknownCategory(model_id.to_owned()))?;
        let variant: u64 = variant.parse().map_err(|_| UnknownCategory(model_id.to_owned()))?;
        self.model(cat, variant)
    }
}

/// The surface finish of a category's objects (what a depth sensor sees of them): bare-metal
/// cookware, cans, cutlery and tools; glazed ceramic and glossy plastic; glass. Everything else is
/// matte (card, paper, wood, fabric, produce, matte plastic). A real asset keeps a finish its file
/// states (a glTF base colour with alpha under ½: transparent) and otherwise takes its category's.
pub fn finish_of(category: &str) -> Finish {
    match category {
        "can" | "tuna_can" | "cooking_pot" | "frying_pan" | "fork" | "knife" | "spoon" | "ladle"
        | "whisk" | "wrench" | "pliers" | "gas_cylinder" | "drum" => Finish::Metal,
        "bottle" | "jar" | "ketchup_bottle" | "spray_bottle" | "detergent_jug" | "jerrycan" | "mug"
        | "cup" | "plate" | "bowl" | "teapot" | "vase" | "salt_shaker" | "phone" | "remote" | "toy_block"
        | "candle" | "apple" => Finish::Glossy,
        "wine_glass" => Finish::Transparent,
        _ => Finish::Matte,
    }
}

fn build_procedural(c: &Category, variant: u64) -> ObjectModel {
    let mut rng = Rng::for_stage(variant, 0, c.name);
    let shape = (c.build)(&mut rng).centered();
    let mut mesh = shape.mesh;
    if mesh.normals.len() != mesh.positions_m.len() {
        mesh.compute_normals();
    }
    let base = *rng.pick(c.colors);
    let jitter = |x: f32, r: &mut Rng| (x * r.rangef(0.85, 1.15)).clamp(0.0, 1.0);
    let color = [jitter(base[0], &mut rng), jitter(base[1], &mut rng), jitter(base[2], &mut rng), 1.0];
    let size_m = mesh.size_m();
    ObjectModel {
        model_id: format!("{}#{variant}", c.name),
        category: c.name.to_owned(),
        domain: c.domain,
        split: c.split,
        symmetry: c.symmetry.canonical_label(),
        mesh,
        parts: shape.parts,
        decompose: false,
        size_m,
        material: Material {
            base_color_rgba: color,
            base_color_texture: None,
            density_kg_m3: c.density_kg_m3,
            friction: c.friction,
            restitution: c.restitution,
            finish: finish_of(c.name),
        },
        source: ModelSource::Procedural { variant },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use posebench_core::Split;
    use std::collections::BTreeSet;

    #[test]
    fn catalog_has_enough_categories_per_split_and_domain() {
        let cats = builtin_categories();
        assert!(cats.len() >= 60);
        let names: BTreeSet<_> = cats.iter().map(|c| c.name).collect();
        assert_eq!(names.len(), cats.len(), "names are unique");
        assert!(cats.iter().filter(|c| c.split == Split::ZeroShot).count() >= 30);
        assert!(cats.iter().filter(|c| c.split == Split::Train).count() >= 20);
        for d in Domain::ALL {
            assert!(cats.iter().filter(|c| c.domain == d).count() >= 10, "{d}");
        }
    }

    #[test]
    fn every_category_builds_valid_distinct_centred_meshes() {
        let catalog = Catalog::builtin();
        for c in catalog.categories() {
            let mut looks = Vec::new();
            for v in 0..5 {
                let m = catalog.model(c.name, v).unwrap();
                m.mesh.validate().unwrap_or_else(|e| panic!("{}: {e}", m.model_id));
                assert!(!m.parts.is_empty(), "{}: collider", m.model_id);
                let (lo, hi) = m.mesh.bounds().unwrap();
                for k in 0..3 {
                    assert!((lo[k] + hi[k]).abs() < 1e-4, "{}: not centred", m.model_id);
                    assert!(m.size_m[k] > 0.004 && m.size_m[k] < 0.7, "{}: size {:?}", m.model_id, m.size_m);
                }
                looks.push((m.size_m, m.material.base_color_rgba));
            }
            // Visibly different: 2 mm in some side, or a colour channel off by 0.05.
            for i in 0..5 {
                for j in 0..i {
                    let size = (0..3).any(|k| (looks[i].0[k] - looks[j].0[k]).abs() > 0.002);
                    let colour = (0..3).any(|k| (looks[i].1[k] - looks[j].1[k]).abs() > 0.05);
                    assert!(size || colour, "{}: variants {i} and {j} look the same", c.name);
                }
            }
            // Same id, same mesh.
            assert_eq!(
                catalog.model(c.name, 3).unwrap().mesh,
                catalog.model_by_id(&format!("{}#3", c.name)).unwrap().mesh
            );
        }
    }
}

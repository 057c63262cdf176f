//! Loose produce for the supermarket's crates and bargain bins: prolate and lumpy shapes that come to
//! rest lying, whatever way they were dropped.

use super::Category;
use crate::shapes::{lathe, rot_x};
use posebench_core::Axis::Z;
use posebench_core::Domain::Supermarket;
use posebench_core::Split::ZeroShot;
use posebench_core::SymmetryGroup;
use std::f32::consts::{FRAC_PI_2, PI};

/// A prolate solid of revolution about z: `rad` at the equator, half length `half`, with the radius
/// scaled by `lump(t)` along the axis (t from 0 to π).
fn prolate_z(rad: f32, half: f32, lump: impl Fn(f32) -> f32) -> crate::shapes::Shape {
    let prof: Vec<(f32, f32)> = (0..=16)
        .map(|i| {
            let t = PI * i as f32 / 16.0;
            let r = if i == 0 || i == 16 { 0.0 } else { (rad * t.sin() * lump(t)).max(0.0) };
            (r, half * (1.0 - t.cos()))
        })
        .collect();
    lathe(&prof, 24, true).map(|p| rot_x(p, FRAC_PI_2))
}

/// The produce categories.
pub(super) fn categories() -> Vec<Category> {
    vec![
        Category {
            name: "lemon",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::Cylinder(Z),
            frame: "long axis z (tips at ±z); y up as it lies (any roll)",
            density_kg_m3: 950.0,
            friction: 0.6,
            restitution: 0.2,
            colors: rgb![0.95,0.85,0.15; 0.9,0.8,0.1; 0.6,0.8,0.2],
            build: |r| {
                let (rad, half) = (r.rangef(0.026, 0.032), r.rangef(0.038, 0.046));
                // Pointed tips: the radius falls faster near both ends.
                prolate_z(rad, half, |t| t.sin().max(0.0).powf(0.35))
            },
        },
        Category {
            name: "potato",
            domain: Supermarket,
            split: ZeroShot,
            symmetry: SymmetryGroup::None,
            frame: "long axis z, y up (its flattest axis), x width",
            density_kg_m3: 1080.0,
            friction: 0.7,
            restitution: 0.1,
            colors: rgb![0.75,0.6,0.4; 0.65,0.5,0.3; 0.6,0.35,0.3],
            build: |r| {
                let (rad, half) = (r.rangef(0.025, 0.035), r.rangef(0.04, 0.06));
                let (bump, phase) = (r.rangef(0.05, 0.12), r.rangef(0.0, PI));
                let (flat, taper) = (r.rangef(0.7, 0.85), r.rangef(0.05, 0.15));
                prolate_z(rad, half, |t| 1.0 + bump * (3.0 * t + phase).sin() - taper * (t / PI))
                    .scale([1.0, flat, 1.0])
            },
        },
    ]
}

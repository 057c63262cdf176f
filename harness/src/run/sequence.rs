//! A sequence suite's camera motion: the main camera's pose at every frame (`plan::sequence`).

use crate::plan::sequence::{CameraMotion, SequenceConfig};
use nalgebra::{Rotation3, Vector3};
use posebench_core::rng::Rng;
use posebench_core::{CameraIntrinsics, Pose, Scene};
use std::f64::consts::PI;

/// The shake's three frequencies, as multiples of `shake_hz` (incommensurate, so the sum does not
/// repeat within a sequence).
const SHAKE_HARMONICS: [f64; 3] = [0.61, 1.0, 1.73];

/// The point the camera looks at: on its optical axis at the mean depth of the objects whose
/// centres it sees (1 m when it sees none). From the scene alone.
pub fn look_at_point(scene: &Scene, k: &CameraIntrinsics, world_from_camera: &Pose) -> Vector3<f64> {
    let camera_from_world = world_from_camera.inverse();
    let depths: Vec<f64> = scene
        .objects
        .iter()
        .filter_map(|o| {
            let p = camera_from_world.transform_point(&o.world_from_object.translation_m.into());
            let (u, v) = (k.fx_px * p.x / p.z + k.cx_px, k.fy_px * p.y / p.z + k.cy_px);
            let inside = p.z > 0.05
                && (0.0..f64::from(k.width_px)).contains(&u)
                && (0.0..f64::from(k.height_px)).contains(&v);
            inside.then_some(p.z)
        })
        .collect();
    let d = if depths.is_empty() { 1.0 } else { depths.iter().sum::<f64>() / depths.len() as f64 };
    world_from_camera.transform_point(&nalgebra::Point3::new(0.0, 0.0, d)).coords
}

/// `world_from_camera` at each frame of the sequence, from the scene's main camera `start`
/// looking at `pivot`; the handheld shake is seeded by `seed`.
pub fn camera_path(cfg: &SequenceConfig, start: &Pose, pivot: &Vector3<f64>, seed: u64) -> Vec<Pose> {
    let n = cfg.frames;
    match cfg.camera {
        CameraMotion::Static => vec![*start; n as usize],
        CameraMotion::Orbit => (0..n)
            .map(|k| {
                // Centred on the scene's camera: from −arc/2 to +arc/2.
                let s = f64::from(k) / f64::from(n - 1) - 0.5;
                let turn =
                    Rotation3::from_axis_angle(&Vector3::z_axis(), (cfg.orbit_arc_deg() * s).to_radians());
                Pose::new(turn * start.rotation, pivot + turn * (start.translation_m - pivot))
            })
            .collect(),
        CameraMotion::Handheld => {
            let mut rng = Rng::for_stage(seed, 0, "sequence/handheld");
            // Phases per degree of freedom (3 translations, 3 rotations) and harmonic.
            let phases: Vec<[f64; 3]> = (0..6).map(|_| [0; 3].map(|_| rng.unit() * 2.0 * PI)).collect();
            // Three unit sinusoids per axis have RMS √(3/2) each; over three axes the norm's RMS is
            // 3/√2 times the amplitude.
            let amp_t = cfg.shake_mm() * 1e-3 * 2f64.sqrt() / 3.0;
            let amp_r = cfg.shake_deg().to_radians() * 2f64.sqrt() / 3.0;
            (0..n)
                .map(|k| {
                    let t = cfg.timestamp_s(k);
                    let wave = |dof: usize| -> f64 {
                        SHAKE_HARMONICS
                            .iter()
                            .zip(&phases[dof])
                            .map(|(h, phi)| (2.0 * PI * h * cfg.shake_hz() * t + phi).sin())
                            .sum()
                    };
                    let dt = Vector3::new(wave(0), wave(1), wave(2)) * amp_t;
                    let dr = Vector3::new(wave(3), wave(4), wave(5)) * amp_r;
                    start.compose(&Pose::new(Rotation3::new(dr), dt))
                })
                .collect()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(camera: &str, extra: &str) -> SequenceConfig {
        toml::from_str(&format!("frames = 200\nrate_hz = 30\ncamera = '{camera}'\n{extra}")).unwrap()
    }

    #[test]
    fn an_orbit_keeps_its_distance_and_sweeps_its_arc() {
        let start = Pose::new(Rotation3::from_euler_angles(2.0, 0.1, 0.3), Vector3::new(1.0, 0.5, 1.2));
        let pivot = Vector3::new(0.2, 0.1, 0.7);
        let path = camera_path(&cfg("orbit", "orbit_arc_deg = 40"), &start, &pivot, 1);
        for p in &path {
            assert!(((p.translation_m - pivot).norm() - (start.translation_m - pivot).norm()).abs() < 1e-12);
        }
        let sweep = path[0].rotation.angle_to(&path[199].rotation).to_degrees();
        assert!((sweep - 40.0).abs() < 1e-9, "{sweep}");
        // The pivot stays where the camera looks: same camera-frame point throughout.
        let seen = |p: &Pose| p.inverse().transform_point(&pivot.into());
        assert!((seen(&path[0]) - seen(&path[150])).norm() < 1e-12);
    }

    #[test]
    fn a_handheld_shake_has_its_rms_and_is_seeded() {
        let start = Pose::identity();
        let c = cfg("handheld", "shake_mm = 5\nshake_deg = 2\nshake_hz = 3");
        let path = camera_path(&c, &start, &Vector3::zeros(), 9);
        let rms = |f: &dyn Fn(&Pose) -> f64| (path.iter().map(|p| f(p).powi(2)).sum::<f64>() / 200.0).sqrt();
        let t_mm = rms(&|p| p.translation_m.norm() * 1e3);
        let r_deg = rms(&|p| p.rotation.angle().to_degrees());
        // 200 frames at 30 Hz see ~12 periods of the slowest harmonic: within 20 %.
        assert!((t_mm / 5.0 - 1.0).abs() < 0.2, "{t_mm}");
        assert!((r_deg / 2.0 - 1.0).abs() < 0.2, "{r_deg}");
        assert_eq!(path, camera_path(&c, &start, &Vector3::zeros(), 9));
        assert_ne!(path, camera_path(&c, &start, &Vector3::zeros(), 10));
        assert!(camera_path(&cfg("static", ""), &start, &Vector3::zeros(), 9).iter().all(|p| *p == start));
    }
}

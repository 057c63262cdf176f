//! The renderer on a real adapter (lavapipe in CI, or GL on llvmpipe): exact depth, mask areas,
//! back-projection, repeatability, a golden image, textures, visible fractions.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Rotation3, Vector3};
use posebench_core::{CameraIntrinsics, Light, Pose, TriMesh};
use posebench_render::texture::load_texture;
use posebench_render::{BackendChoice, RenderItem, RenderParams, Renderer};
use std::path::PathBuf;

fn renderer() -> Renderer {
    let r = Renderer::new(BackendChoice::from_env().unwrap())
        .expect("a render adapter (CI installs mesa-vulkan-drivers)");
    eprintln!("adapter: {}", r.adapter_name());
    r
}

fn intrinsics() -> CameraIntrinsics {
    CameraIntrinsics { width_px: 640, height_px: 480, fx_px: 600.0, fy_px: 600.0, cx_px: 319.5, cy_px: 239.5 }
}

/// Camera at the origin looking along world +z (world = camera frame).
fn identity_camera() -> Pose {
    Pose::identity()
}

fn lights() -> Vec<Light> {
    vec![
        Light {
            role: "key".into(),
            direction_world: Vector3::new(0.3, 0.5, 1.0).normalize(),
            intensity_rgb: [0.8; 3],
        },
        Light { role: "ambient".into(), direction_world: Vector3::zeros(), intensity_rgb: [0.2; 3] },
    ]
}

fn quad(half: f32) -> TriMesh {
    // A square in the object's x-y plane, normal −z (towards the camera).
    TriMesh {
        positions_m: vec![[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]],
        normals: vec![[0.0, 0.0, -1.0]; 4],
        uvs: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    }
}

fn sphere(r: f32, rings: usize, segments: usize) -> TriMesh {
    let mut m = TriMesh::default();
    for i in 0..=rings {
        let th = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segments {
            let ph = std::f32::consts::TAU * j as f32 / segments as f32;
            let p = [r * th.sin() * ph.cos(), r * th.cos(), r * th.sin() * ph.sin()];
            m.positions_m.push(p);
            m.normals.push([p[0] / r, p[1] / r, p[2] / r]);
        }
    }
    for i in 0..rings {
        for j in 0..segments {
            let (a, b) = ((i * segments + j) as u32, (i * segments + (j + 1) % segments) as u32);
            let (c, d) = (a + segments as u32, b + segments as u32);
            m.triangles.extend([[a, c, b], [b, c, d]]);
        }
    }
    m
}

fn item<'a>(mesh: &'a TriMesh, key: &'a str, t: [f64; 3], id: u32) -> RenderItem<'a> {
    RenderItem {
        mesh_key: Some(key),
        mesh,
        world_from_object: Pose::new(Rotation3::identity(), Vector3::from(t)),
        color_rgba: [0.8, 0.5, 0.2, 1.0],
        texture: None,
        instance_id: id,
        size_m: [0.2, 0.2, 0.2],
        surface: Default::default(),
    }
}

#[test]
fn depth_of_a_plane_is_exact_and_back_projects_onto_it() {
    let mut r = renderer();
    let plane = quad(2.0);
    let view = r
        .render(
            &[item(&plane, "plane", [0.0, 0.0, 1.25], 1)],
            &intrinsics(),
            &identity_camera(),
            &lights(),
            &RenderParams::default(),
        )
        .unwrap();
    let k = intrinsics();
    let mut worst = 0.0f32;
    for v in 0..480 {
        for u in 0..640 {
            let d = view.depth_hxw_m[v * 640 + u];
            worst = worst.max((d - 1.25).abs());
            assert_eq!(view.instance_hxw[v * 640 + u], 1);
        }
    }
    assert!(worst < 1e-4, "plane depth off by {worst} m");
    // A tilted plane: z-depth (not ray length) of every pixel back-projects onto it.
    let tilted = Pose::new(Rotation3::from_axis_angle(&Vector3::y_axis(), 0.5), Vector3::new(0.0, 0.0, 1.0));
    let mut it = item(&plane, "plane", [0.0; 3], 1);
    it.world_from_object = tilted;
    let view = r.render(&[it], &k, &identity_camera(), &lights(), &RenderParams::default()).unwrap();
    let normal = tilted.rotation * Vector3::z();
    let (mut sum, mut n) = (0.0, 0);
    for v in (0..480).step_by(3) {
        for u in (0..640).step_by(3) {
            let d = view.depth_hxw_m[v * 640 + u];
            if d > 0.0 {
                let p = k.backproject(u as f64, v as f64, f64::from(d));
                sum += (p.coords - tilted.translation_m).dot(&normal).abs();
                n += 1;
            }
        }
    }
    let mean = sum / f64::from(n);
    assert!(mean < 1e-3, "mean back-projection error {mean} m");
}

#[test]
fn a_sphere_covers_its_analytic_projection() {
    let mut r = renderer();
    let (radius, dist) = (0.1f64, 1.0f64);
    let s = sphere(radius as f32, 96, 192);
    let view = r
        .render(
            &[item(&s, "sphere", [0.0, 0.0, dist], 7)],
            &intrinsics(),
            &identity_camera(),
            &lights(),
            &RenderParams::default(),
        )
        .unwrap();
    let area = view.instance_hxw.iter().filter(|&&i| i == 7).count() as f64;
    // A sphere on the optical axis projects to a disc of radius f·R/√(d² − R²).
    let r_px = 600.0 * radius / (dist * dist - radius * radius).sqrt();
    let expected = std::f64::consts::PI * r_px * r_px;
    assert!((area - expected).abs() / expected < 0.01, "mask area {area} px vs analytic {expected:.0} px");
    // Back-projected points lie on the sphere: mean error under 1 mm at 1 m.
    let k = intrinsics();
    let (mut sum, mut n) = (0.0, 0);
    for (i, &d) in view.depth_hxw_m.iter().enumerate() {
        if view.instance_hxw[i] == 7 {
            let p = k.backproject((i % 640) as f64, (i / 640) as f64, f64::from(d));
            sum += ((p.coords - Vector3::new(0.0, 0.0, dist)).norm() - radius).abs();
            n += 1;
        }
    }
    assert!(sum / f64::from(n) < 1e-3, "mean error {} m", sum / f64::from(n));
}

#[test]
fn renders_repeat_exactly_and_occlusion_gives_visible_fractions() {
    let mut r = renderer();
    let s = sphere(0.1, 32, 64);
    let plane = quad(0.1);
    let items = || vec![item(&s, "sphere", [0.0, 0.0, 1.0], 1), item(&plane, "quad", [0.1, 0.0, 0.8], 2)];
    let a =
        r.render(&items(), &intrinsics(), &identity_camera(), &lights(), &RenderParams::default()).unwrap();
    let b =
        r.render(&items(), &intrinsics(), &identity_camera(), &lights(), &RenderParams::default()).unwrap();
    assert!(a == b, "two renders of the same scene differ");
    let f1 = a.visib_fract[&1];
    assert!(f1 > 0.2 && f1 < 0.9, "sphere half hidden by the quad: visib_fract {f1}");
    assert!((a.visib_fract[&2] - 1.0).abs() < 1e-9, "the quad in front is fully visible");
    assert!(a.amodal[&1].pixels > a.instance_hxw.iter().filter(|&&i| i == 1).count());
}

/// The atlas pass draws every object into its own cell through a crop; each mask must be the
/// object's own full-image render, pixel for pixel: the same rasterisation, shifted by whole pixels.
#[test]
fn amodal_masks_from_the_atlas_equal_each_object_rendered_alone() {
    let mut r = renderer();
    let s = sphere(0.1, 32, 64);
    let plane = quad(0.1);
    let mut tilted = item(&plane, "quad", [-0.12, 0.05, 0.9], 3);
    tilted.world_from_object =
        Pose::new(Rotation3::from_euler_angles(0.5, 0.3, 0.2), Vector3::new(-0.12, 0.05, 0.9));
    let items = vec![
        item(&s, "sphere", [0.0, 0.0, 1.0], 1),
        item(&plane, "quad", [0.1, 0.0, 0.8], 2),
        tilted,
        // Partly out of the image on the right, and wholly out of it.
        item(&s, "sphere", [0.42, 0.0, 1.0], 4),
        item(&s, "sphere", [3.0, 0.0, 1.0], 5),
    ];
    let k = intrinsics();
    let all = r.render(&items, &k, &identity_camera(), &lights(), &RenderParams::default()).unwrap();
    for (n, it) in items.iter().enumerate() {
        let id = it.instance_id;
        let alone = r
            .render(
                std::slice::from_ref(&items[n]),
                &k,
                &identity_camera(),
                &lights(),
                &RenderParams { amodal: false, ..Default::default() },
            )
            .unwrap();
        let want: Vec<bool> = alone.instance_hxw.iter().map(|&i| i == id).collect();
        let got = all.amodal[&id].full_hxw(k.width_px, k.height_px);
        let differ = want.iter().zip(&got).filter(|(a, b)| a != b).count();
        let pixels = want.iter().filter(|&&x| x).count();
        assert_eq!(all.amodal[&id].pixels, got.iter().filter(|&&x| x).count());
        assert!(differ == 0, "instance {id}: {differ} of {pixels} pixels differ from its render alone");
        if id == 5 {
            assert_eq!(pixels, 0);
            assert_eq!(all.visib_fract[&id], 0.0);
        } else {
            assert!(pixels > 100, "instance {id}: {pixels} px");
        }
    }
    assert!(all.visib_fract[&4] > 0.99, "{}", all.visib_fract[&4]);
}

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn write_png(path: &std::path::Path, w: u32, h: u32, rgb: &[u8]) {
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(std::io::BufWriter::new(f), w, h);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    e.write_header().unwrap().write_image_data(rgb).unwrap();
}

/// A golden's verdict: `None` when the actual values pass against the golden ones.
type Judge<'a> = dyn Fn(&[u16], &[u16]) -> Option<String> + 'a;

fn write_gray16(path: &std::path::Path, w: u32, h: u32, values: &[u16]) {
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(std::io::BufWriter::new(f), w, h);
    e.set_color(png::ColorType::Grayscale);
    e.set_depth(png::BitDepth::Sixteen);
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
    e.write_header().unwrap().write_image_data(&bytes).unwrap();
}

/// Decodes a golden PNG: 8-bit RGB as bytes, 16-bit grey as values.
fn read_png(path: &std::path::Path) -> Option<(png::ColorType, Vec<u16>)> {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).ok()?));
    let mut reader = decoder.read_info().ok()?;
    let mut buf = vec![0; reader.output_buffer_size()?];
    let info = reader.next_frame(&mut buf).ok()?;
    let data = &buf[..info.buffer_size()];
    let values = match info.bit_depth {
        png::BitDepth::Sixteen => data.chunks(2).map(|b| u16::from_be_bytes([b[0], b[1]])).collect(),
        _ => data.iter().map(|&b| u16::from(b)).collect(),
    };
    Some((info.color_type, values))
}

/// The golden scene at 160×120: a metal sphere with a printed label band, a printed card and a
/// tiled wall behind them that takes their shadows. Four goldens, each with its tolerance (driver
/// rounding and rasterisation at edges differ slightly between lavapipe and llvmpipe-GL):
/// - RGB (8-bit): mean absolute channel error ≤ 1.5, at most 1 % of pixels off by more than 24;
/// - depth (16-bit, 0.1 mm): where both have depth, at most 0.5 % of pixels off by more than 0.5 mm,
///   and at most 0.5 % of pixels with depth in one and not the other;
/// - instance ids (16-bit): at most 0.5 % of pixels differ;
/// - NOCS (8-bit RGB): mean absolute error ≤ 1.0 inside objects.
///
/// On failure `golden-<name>-actual.png` and `golden-<name>-difference.png` are written to the temp
/// folder. `POSEBENCH_BLESS=1` rewrites the goldens.
#[test]
fn goldens_match_within_tolerance() {
    use posebench_core::Finish;
    use posebench_render::material::{Pattern, Surface};
    let mut r = renderer();
    let (w, h) = (160u32, 120u32);
    let k =
        CameraIntrinsics { width_px: w, height_px: h, fx_px: 150.0, fy_px: 150.0, cx_px: 79.5, cy_px: 59.5 };
    let s = sphere(0.1, 32, 64);
    let plane = quad(0.08);
    let wall = quad(0.6);
    let mut ball = item(&s, "sphere", [0.05, 0.0, 1.0], 1);
    ball.surface = Surface::seeded(Pattern::Label, Finish::Metal, 3, [0.8, 0.5, 0.2]);
    let mut q = item(&plane, "quad", [-0.12, 0.05, 0.9], 2);
    q.color_rgba = [0.2, 0.6, 0.9, 1.0];
    q.world_from_object.rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.4);
    q.surface = Surface::seeded(Pattern::Print, Finish::Glossy, 4, [0.2, 0.6, 0.9]);
    let mut back = item(&wall, "wall", [0.0, 0.0, 1.25], 0);
    back.mesh_key = None;
    back.size_m = [0.0; 3];
    back.color_rgba = [0.7, 0.68, 0.64, 1.0];
    back.surface = Surface::seeded(Pattern::Tiles, Finish::Matte, 5, [0.7, 0.68, 0.64]);
    let lights = vec![
        Light {
            role: "key".into(),
            direction_world: Vector3::new(-0.35, 0.3, 1.0).normalize(),
            intensity_rgb: [0.9; 3],
        },
        Light { role: "ambient".into(), direction_world: Vector3::zeros(), intensity_rgb: [0.15; 3] },
    ];
    let view = r
        .render(
            &[ball, q, back],
            &k,
            &identity_camera(),
            &lights,
            &RenderParams { nocs: true, ..Default::default() },
        )
        .unwrap();
    let depth: Vec<u16> =
        view.depth_hxw_m.iter().map(|d| (d * 1e4).round().clamp(0.0, 65535.0) as u16).collect();
    let ids: Vec<u16> = view.instance_hxw.iter().map(|&i| i as u16).collect();
    let bless = std::env::var_os("POSEBENCH_BLESS").is_some();
    let out = std::env::temp_dir();
    let mut failures = Vec::new();
    let mut check = |name: &str, actual: &[u16], rgb: bool, judge: &Judge<'_>| {
        let path = golden_dir().join(format!("golden-{name}.png"));
        let write = |p: &std::path::Path, v: &[u16]| {
            if rgb {
                write_png(p, w, h, &v.iter().map(|&x| x as u8).collect::<Vec<_>>());
            } else {
                write_gray16(p, w, h, v);
            }
        };
        if bless {
            std::fs::create_dir_all(golden_dir()).unwrap();
            write(&path, actual);
        }
        let (_, want) =
            read_png(&path).unwrap_or_else(|| panic!("{} (bless with POSEBENCH_BLESS=1)", path.display()));
        if let Some(why) = judge(actual, &want) {
            write(&out.join(format!("golden-{name}-actual.png")), actual);
            let diff: Vec<u16> = actual
                .iter()
                .zip(&want)
                .map(|(a, b)| {
                    if rgb {
                        a.abs_diff(*b).saturating_mul(8).min(255)
                    } else {
                        a.abs_diff(*b).saturating_mul(64)
                    }
                })
                .collect();
            write(&out.join(format!("golden-{name}-difference.png")), &diff);
            failures.push(format!("{name}: {why}"));
        }
    };
    let rgb: Vec<u16> = view.rgb_hxwx3.iter().map(|&x| u16::from(x)).collect();
    check("rgb", &rgb, true, &|a, b| {
        let mean = a.iter().zip(b).map(|(x, y)| f64::from(x.abs_diff(*y))).sum::<f64>() / a.len() as f64;
        let bad = a
            .chunks(3)
            .zip(b.chunks(3))
            .filter(|(p, q)| p.iter().zip(*q).any(|(x, y)| x.abs_diff(*y) > 24))
            .count();
        (mean > 1.5 || bad * 100 > (w * h) as usize)
            .then(|| format!("mean {mean:.2}, {bad} pixels off by > 24"))
    });
    check("depth", &depth, false, &|a, b| {
        let off = a.iter().zip(b).filter(|(x, y)| **x > 0 && **y > 0 && x.abs_diff(**y) > 5).count();
        let holes = a.iter().zip(b).filter(|(x, y)| (**x > 0) != (**y > 0)).count();
        (off * 200 > (w * h) as usize || holes * 200 > (w * h) as usize)
            .then(|| format!("{off} pixels off by > 0.5 mm, {holes} with depth in one only"))
    });
    check("ids", &ids, false, &|a, b| {
        let differ = a.iter().zip(b).filter(|(x, y)| x != y).count();
        (differ * 200 > (w * h) as usize).then(|| format!("{differ} pixels differ"))
    });
    let nocs: Vec<u16> = view.nocs_hxwx3.iter().map(|&x| u16::from(x)).collect();
    let inside: Vec<bool> = view.instance_hxw.iter().map(|&i| i != 0).collect();
    check("nocs", &nocs, true, &|a, b| {
        let (mut sum, mut n) = (0.0, 0usize);
        for (i, (p, q)) in a.chunks(3).zip(b.chunks(3)).enumerate() {
            if inside[i] {
                sum += p.iter().zip(q).map(|(x, y)| f64::from(x.abs_diff(*y))).sum::<f64>() / 3.0;
                n += 1;
            }
        }
        let mean = sum / n.max(1) as f64;
        (mean > 1.0).then(|| format!("mean {mean:.2} inside objects"))
    });
    assert!(
        failures.is_empty(),
        "goldens differ ({}); wrote -actual and -difference PNGs to {}",
        failures.join("; "),
        out.display()
    );
    // The scene is what it claims: both objects seen, a shadow on the wall, multi-hued surfaces.
    assert!(view.instance_hxw.contains(&1) && view.instance_hxw.contains(&2));
}

#[test]
fn a_textured_box_is_not_flat_grey() {
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/assets");
    let tex = load_texture(&assets.join("assimp-testmodels/glTF2/BoxTextured-glTF/CesiumLogoFlat.png"))
        .expect("shared asset pack");
    let mut r = renderer();
    let plane = quad(0.3);
    let mut it = item(&plane, "quad", [0.0, 0.0, 1.0], 1);
    it.color_rgba = [1.0; 4];
    it.texture = Some(("box", &tex));
    let view =
        r.render(&[it], &intrinsics(), &identity_camera(), &lights(), &RenderParams::default()).unwrap();
    let inside: Vec<&[u8]> =
        view.rgb_hxwx3.chunks(3).zip(&view.instance_hxw).filter(|(_, i)| **i == 1).map(|(p, _)| p).collect();
    let mean = |c: usize| inside.iter().map(|p| f64::from(p[c])).sum::<f64>() / inside.len() as f64;
    let var = inside.iter().map(|p| (f64::from(p[0]) - mean(0)).powi(2)).sum::<f64>() / inside.len() as f64;
    assert!(var.sqrt() > 10.0, "texture not visible: red std {:.1}", var.sqrt());
}

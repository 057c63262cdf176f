//! Scene generation end to end: every domain settles into a plausible scene; the same seed gives
//! bitwise-identical poses (pinned by a committed digest); articulated parts stay on their joints.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use posebench_core::{Domain, Scene};
use posebench_scenes::{Catalog, SceneSpec, SettleParams, generate_scene};

fn spec(domain: Domain, index: u64, seed: u64, n: usize) -> SceneSpec {
    let catalog = Catalog::builtin();
    SceneSpec {
        scene_id: format!("{domain}-{index}"),
        domain,
        seed,
        index,
        max_objects: n,
        categories: catalog.category_names().into_iter().map(|c| c.0).collect(),
        owed: Vec::new(),
        fridge: false,
    }
}

/// FNV-1a over the bits of every settled pose, instance by instance.
fn digest(scene: &Scene) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |x: f64| {
        for b in x.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for o in &scene.objects {
        for v in o.world_from_object.rotation.matrix().iter() {
            eat(*v);
        }
        for v in o.world_from_object.translation_m.iter() {
            eat(*v);
        }
    }
    h
}

#[test]
fn each_domain_settles_into_a_plausible_scene() {
    let catalog = Catalog::builtin();
    for (i, domain) in Domain::ALL.into_iter().enumerate() {
        let t = std::time::Instant::now();
        let scene =
            generate_scene(&spec(domain, i as u64, 7, 30), &catalog, &SettleParams::default()).unwrap();
        eprintln!(
            "{domain}: {} objects, {} removed, {} steps, settled {}, {:?}",
            scene.objects.len(),
            scene.removed.len(),
            scene.settle_steps,
            scene.settled,
            t.elapsed()
        );
        for r in &scene.removed {
            eprintln!("  removed {} {}: {}", r.model_id, r.reason, r.detail);
        }
        assert!(scene.objects.len() >= 15, "{domain}: only {} objects", scene.objects.len());
        assert!(
            scene.removed.len() * 5 <= scene.objects.len() + scene.removed.len(),
            "{domain}: too many removed"
        );
        for o in &scene.objects {
            let z = o.world_from_object.translation_m.z;
            assert!(z > 0.0 && z < 2.5, "{}: z = {z}", o.model_id);
            assert!(o.settle.penetration_m <= 0.005);
        }
        for o in scene.objects.iter().filter(|o| !o.settle.at_rest) {
            eprintln!(
                "  moving {} v={:.4} w={:.4} z={:.3}",
                o.model_id,
                o.settle.residual_speed_mps,
                o.settle.residual_angular_radps,
                o.world_from_object.translation_m.z
            );
        }
        let at_rest = scene.objects.iter().filter(|o| o.settle.at_rest).count();
        assert!(
            at_rest * 100 >= scene.objects.len() * 85,
            "{domain}: {at_rest} of {} at rest",
            scene.objects.len()
        );
        if domain == Domain::Household {
            let drawer = scene.fixtures.iter().find(|f| f.name == "cabinet/drawer").unwrap();
            let door = scene.fixtures.iter().find(|f| f.name == "cabinet/door").unwrap();
            let dj = drawer.joint.as_ref().unwrap();
            assert_eq!(dj.kind, "prismatic");
            assert!(dj.position >= dj.limits[0] - 0.01 && dj.position <= dj.limits[1] + 0.01);
            assert_eq!(door.joint.as_ref().unwrap().kind, "revolute");
            // The drawer is an open tray: its walls are parts of its body, its front (a
            // `drawer_front`, an evaluated object) too, and things lie in it.
            let walls: Vec<_> = scene
                .fixtures
                .iter()
                .filter(|f| f.attached_to.as_deref() == Some("cabinet/drawer"))
                .collect();
            assert_eq!(walls.len(), 3, "back and two sides");
            let on = |name: &str| {
                scene
                    .objects
                    .iter()
                    .filter(|o| o.attached_to.as_deref() == Some(name))
                    .map(|o| o.category.as_str())
                    .collect::<Vec<_>>()
            };
            assert_eq!(on("cabinet/drawer"), ["drawer_front"]);
            assert_eq!(on("cabinet/door"), ["cabinet_door"]);
            let floor = drawer.world_from_fixture.translation_m;
            let (half_x, half_y) = (drawer.size_m.x / 2.0, drawer.size_m.y / 2.0);
            let inside = scene
                .objects
                .iter()
                .filter(|o| o.attached_to.is_none())
                .filter(|o| {
                    let t = o.world_from_object.translation_m;
                    (t.x - floor.x).abs() < half_x
                        && (t.y - floor.y).abs() < half_y
                        && t.z > floor.z
                        && t.z < floor.z + 0.2
                })
                .count();
            assert!(inside >= 3, "{inside} objects in the drawer");
        }
    }
}

#[test]
fn same_seed_gives_bitwise_identical_poses() {
    let catalog = Catalog::builtin();
    let a = generate_scene(&spec(Domain::Logistics, 2, 99, 20), &catalog, &SettleParams::default()).unwrap();
    let b = generate_scene(&spec(Domain::Logistics, 2, 99, 20), &catalog, &SettleParams::default()).unwrap();
    assert_eq!(digest(&a), digest(&b));
    assert_eq!(a, b);
    let c = generate_scene(&spec(Domain::Logistics, 2, 100, 20), &catalog, &SettleParams::default()).unwrap();
    assert_ne!(digest(&a), digest(&c), "a different seed must give a different scene");
}

/// Digests of settled poses for fixed seeds, committed. A change in the generator, the catalog, the
/// settling parameters or rapier's trajectory shows up here; update the constants only on purpose,
/// saying why in the commit.
const PINNED_DIGESTS: [(Domain, u64); 3] = [
    (Domain::Supermarket, 3637283852258069234),
    (Domain::Household, 506953316419879810),
    (Domain::Logistics, 13327093670957999519),
];

#[test]
fn settled_poses_match_the_pinned_digests() {
    let catalog = Catalog::builtin();
    let mut got = Vec::new();
    for (i, (domain, _)) in PINNED_DIGESTS.iter().enumerate() {
        let scene =
            generate_scene(&spec(*domain, i as u64, 20261212, 25), &catalog, &SettleParams::default())
                .unwrap();
        got.push((*domain, digest(&scene)));
    }
    assert_eq!(got, PINNED_DIGESTS, "settled poses changed: {got:?}");
}

#[test]
fn results_do_not_depend_on_threads() {
    // The same scenes generated on two threads at once and one after the other.
    let catalog = Catalog::builtin();
    let specs: Vec<SceneSpec> =
        Domain::ALL.iter().enumerate().map(|(i, d)| spec(*d, i as u64, 5, 15)).collect();
    let sequential: Vec<u64> = specs
        .iter()
        .map(|s| digest(&generate_scene(s, &catalog, &SettleParams::default()).unwrap()))
        .collect();
    let parallel: Vec<u64> = std::thread::scope(|scope| {
        let handles: Vec<_> = specs
            .iter()
            .map(|s| scope.spawn(|| digest(&generate_scene(s, &catalog, &SettleParams::default()).unwrap())))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(sequential, parallel);
}

/// A category-balanced suite of six small scenes: how many of the zero-shot pool's categories
/// are placed, and the largest count over the smallest.
fn coverage(balanced: bool) -> (usize, usize, Vec<Scene>) {
    use posebench_core::Split;
    let catalog = Catalog::builtin();
    let pool = catalog.categories_of(Split::ZeroShot);
    let mut specs: Vec<SceneSpec> = (0..6)
        .map(|i| SceneSpec { categories: pool.clone(), ..spec(Domain::ALL[i % 3], i as u64, 11, 20) })
        .collect();
    if balanced {
        posebench_scenes::balance::owe(&mut specs, &catalog, 2);
    }
    let scenes: Vec<Scene> =
        specs.iter().map(|s| generate_scene(s, &catalog, &SettleParams::default()).unwrap()).collect();
    let placed = |c: &String| scenes.iter().flat_map(|s| &s.objects).filter(|o| o.category == *c).count();
    let present = pool.iter().filter(|c| placed(c) > 0).count();
    let owed_placed: usize = specs
        .iter()
        .zip(&scenes)
        .map(|(sp, sc)| {
            let mut left = sp.owed.clone();
            for o in &sc.objects {
                if let Some(k) = left.iter().position(|c| *c == o.category) {
                    left.remove(k);
                }
            }
            sp.owed.len() - left.len()
        })
        .sum();
    eprintln!(
        "balanced {balanced}: {present} of {} categories placed, {owed_placed} of {} owed",
        pool.len(),
        specs.iter().map(|s| s.owed.len()).sum::<usize>()
    );
    (present, pool.len(), scenes)
}

#[test]
fn a_balanced_suite_places_what_it_owes_and_covers_the_pool() {
    let (plain, pool, _) = coverage(false);
    let (balanced, _, scenes) = coverage(true);
    // Six scenes of 20 objects cannot hold the whole pool twice over, but balance must bring in
    // nearly every category, far more than the layouts' own draws.
    assert!(balanced >= pool * 9 / 10, "balanced: {balanced} of {pool}");
    assert!(balanced > plain + 5, "balanced {balanced} vs plain {plain}");
    // Deterministic: the owed lists and the draws depend on the seed only.
    let (_, _, again) = coverage(true);
    assert_eq!(scenes, again);
    for s in &scenes {
        assert!(s.objects.len() >= 10, "{}: {} objects", s.scene_id, s.objects.len());
    }
}

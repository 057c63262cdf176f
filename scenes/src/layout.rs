//! The three domain layouts. Each turns a seeded generator and a pool of categories into fixtures
//! (static, or articulated with a joint) and object placements above their supports, ready to settle.
//!
//! World frame: z up, floor at z = 0. An object standing upright has its y axis along world z:
//! `world_from_object = R_z(yaw) · R_x(90°)`, so its front (+z) faces world −y, where cameras stand.
//!
//! - **supermarket**: a shelving unit (2–5 shelves) with products in facings (same product side by
//!   side, one or two deep, some missing, some tipped over), an end cap table, and a basket on the
//!   floor with loose items.
//! - **household**: a kitchen counter on a cabinet with an articulated drawer (prismatic joint, partly
//!   open) and door (revolute joint, ajar), and a dining table; clutter of dishes, food and everyday
//!   objects on both.
//! - **logistics**: a pallet with stacked shipping boxes, a tote with mixed items, a bin-picking pile
//!   dropped from height, and a conveyor segment with spaced items.

use crate::catalog::{Catalog, ObjectModel};
use crate::physics::{JointInput, Workspace};
use crate::rng::Rng;
use nalgebra::{Rotation3, Vector3};
use posebench_core::{Domain, Light, Pose, SymmetryGroup};
use std::f64::consts::{FRAC_PI_2, PI};

/// A fixture of the plan.
#[derive(Clone, Debug)]
pub struct PlannedFixture {
    /// Unique name.
    pub name: String,
    /// Pose of the box centre.
    pub world_from_fixture: Pose,
    /// Full sides, m.
    pub size_m: Vector3<f64>,
    /// Colour.
    pub color_rgba: [f32; 4],
    /// Joint (articulated parts).
    pub joint: Option<JointInput>,
}

/// An object to drop.
#[derive(Clone, Debug)]
pub struct Placement {
    /// The model.
    pub model: ObjectModel,
    /// Initial pose.
    pub world_from_object: Pose,
}

/// Everything a layout produces.
#[derive(Clone, Debug)]
pub struct LayoutPlan {
    /// Fixtures.
    pub fixtures: Vec<PlannedFixture>,
    /// Objects.
    pub placements: Vec<Placement>,
    /// Region outside which objects are removed.
    pub workspace: Workspace,
    /// Lights.
    pub lights: Vec<Light>,
}

/// The region every layout's objects must stay in (settling removes a body that leaves it); clutter
/// rounds re-settle within the same one.
pub const SCENE_WORKSPACE: Workspace = Workspace { min_m: [-3.0, -3.0, -0.2], max_m: [3.0, 3.0, 3.0] };

/// Upright: object y along world z, then a yaw about world z.
pub fn upright(yaw: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2)
}

/// World-frame extents of an upright object (x, y, z) given its object-frame size.
fn upright_extent(size: [f32; 3]) -> [f64; 3] {
    [f64::from(size[0]), f64::from(size[2]), f64::from(size[1])]
}

struct Builder<'a> {
    rng: Rng,
    catalog: &'a Catalog,
    pool: Vec<String>,
    fixtures: Vec<PlannedFixture>,
    placements: Vec<Placement>,
    max_objects: usize,
}

impl Builder<'_> {
    fn fixture(&mut self, name: String, center: [f64; 3], size: [f64; 3], color: [f32; 3]) -> usize {
        self.fixtures.push(PlannedFixture {
            name,
            world_from_fixture: Pose::new(Rotation3::identity(), Vector3::from(center)),
            size_m: Vector3::from(size),
            color_rgba: [color[0], color[1], color[2], 1.0],
            joint: None,
        });
        self.fixtures.len() - 1
    }

    /// An open box (basket, tote, bin) of outer size `size` with its floor at `base`.
    fn open_box(&mut self, name: &str, c: [f64; 2], base: f64, size: [f64; 3], wall: f64, color: [f32; 3]) {
        let [l, w, h] = size;
        self.fixture(format!("{name}/floor"), [c[0], c[1], base + wall / 2.0], [l, w, wall], color);
        for (k, s) in [-1.0, 1.0].into_iter().enumerate() {
            self.fixture(
                format!("{name}/wall_y{k}"),
                [c[0], c[1] + s * (w - wall) / 2.0, base + h / 2.0],
                [l, wall, h],
                color,
            );
            self.fixture(
                format!("{name}/wall_x{k}"),
                [c[0] + s * (l - wall) / 2.0, c[1], base + h / 2.0],
                [wall, w - 2.0 * wall, h],
                color,
            );
        }
    }

    fn full(&self) -> bool {
        self.placements.len() >= self.max_objects
    }

    fn model(&mut self, category: &str) -> Option<ObjectModel> {
        let variant = self.rng.next_u64() % 100_000;
        self.catalog.model(category, variant).ok()
    }

    fn pick_category(&mut self, prefer: &[Domain]) -> String {
        let preferred: Vec<String> = self
            .pool
            .iter()
            .filter(|c| self.catalog.category_names().iter().any(|(n, d, _)| n == *c && prefer.contains(d)))
            .cloned()
            .collect();
        let from = if preferred.is_empty() || self.rng.chance(0.15) { self.pool.clone() } else { preferred };
        self.rng.pick(&from).clone()
    }

    fn place(&mut self, model: ObjectModel, rotation: Rotation3<f64>, center: [f64; 3]) {
        if !self.full() {
            self.placements
                .push(Placement { model, world_from_object: Pose::new(rotation, Vector3::from(center)) });
        }
    }

    /// Drops `n` objects with random orientations into the region `[lo, hi]` (x, y) from `z0` up,
    /// stacking them in height so that they do not start interpenetrating.
    fn pile(&mut self, n: usize, lo: [f64; 2], hi: [f64; 2], z0: f64, prefer: &[Domain]) {
        let mut z = z0;
        for _ in 0..n {
            if self.full() {
                return;
            }
            let cat = self.pick_category(prefer);
            let Some(model) = self.model(&cat) else { continue };
            let radius = 0.5
                * f64::from(
                    (model.size_m[0].powi(2) + model.size_m[1].powi(2) + model.size_m[2].powi(2)).sqrt(),
                );
            let q = random_rotation(&mut self.rng);
            let x = self
                .rng
                .range(lo[0] + radius.min((hi[0] - lo[0]) / 2.0), hi[0] - radius.min((hi[0] - lo[0]) / 2.0));
            let y = self
                .rng
                .range(lo[1] + radius.min((hi[1] - lo[1]) / 2.0), hi[1] - radius.min((hi[1] - lo[1]) / 2.0));
            self.place(model, q, [x, y, z + radius]);
            z += 2.0 * radius + 0.01;
        }
    }

    /// Places objects upright on a surface in a grid with jitter (clutter on a table or counter).
    fn scatter_on(&mut self, n: usize, lo: [f64; 2], hi: [f64; 2], top_z: f64, prefer: &[Domain]) {
        let cols = ((n as f64).sqrt().ceil() as usize).max(1);
        let rows = n.div_ceil(cols);
        let (cw, ch) = ((hi[0] - lo[0]) / cols as f64, (hi[1] - lo[1]) / rows as f64);
        for k in 0..n {
            if self.full() {
                return;
            }
            // Draw until something fits its cell (a few tries), so nothing starts interpenetrating.
            let fitting = (0..6).find_map(|_| {
                let cat = self.pick_category(prefer);
                let model = self.model(&cat)?;
                let ext = upright_extent(model.size_m);
                (0.5 * (ext[0].powi(2) + ext[1].powi(2)).sqrt() <= 0.5 * cw.min(ch)).then_some((model, ext))
            });
            let Some((model, ext)) = fitting else { continue };
            let (i, j) = (k % cols, k / cols);
            let yaw = self.rng.range(-PI, PI);
            let radius = 0.5 * (ext[0].powi(2) + ext[1].powi(2)).sqrt();
            let slack = [(cw / 2.0 - radius).max(0.0), (ch / 2.0 - radius).max(0.0)];
            let x = lo[0] + cw * (i as f64 + 0.5) + self.rng.range(-slack[0], slack[0] + 1e-9);
            let y = lo[1] + ch * (j as f64 + 0.5) + self.rng.range(-slack[1], slack[1] + 1e-9);
            // Flat things lie flat (already y-up); some others lie on their side.
            let lying = self.rng.chance(0.15) && ext[2] > 1.5 * ext[0].min(ext[1]);
            if lying {
                let r = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
                self.place(model, r, [x, y, top_z + ext[1] / 2.0 + 0.01]);
            } else {
                self.place(model, upright(yaw), [x, y, top_z + ext[2] / 2.0 + 0.005]);
            }
        }
    }
}

/// A rotation uniform on SO(3) (Shoemake's method).
pub fn random_rotation(rng: &mut Rng) -> Rotation3<f64> {
    let (u1, u2, u3) = (rng.unit(), rng.unit(), rng.unit());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let q = nalgebra::Quaternion::new(
        b * (2.0 * PI * u3).cos(),
        a * (2.0 * PI * u2).sin(),
        a * (2.0 * PI * u2).cos(),
        b * (2.0 * PI * u3).sin(),
    );
    nalgebra::UnitQuaternion::from_quaternion(q).to_rotation_matrix()
}

fn lights(rng: &mut Rng, key_strength: f32) -> Vec<Light> {
    let az = rng.range(-0.8, 0.8);
    let el = rng.range(0.6, 1.1);
    let key = Vector3::new(az.sin() * el.cos(), el.cos() * az.cos(), -el.sin()).normalize();
    let fill = Vector3::new(-key.x, -key.y * 0.5, -0.6).normalize();
    let warm = rng.rangef(0.9, 1.1);
    vec![
        Light {
            role: "key".into(),
            direction_world: key,
            intensity_rgb: [key_strength * warm, key_strength, key_strength / warm],
        },
        Light { role: "fill".into(), direction_world: fill, intensity_rgb: [0.35, 0.35, 0.38] },
        Light { role: "ambient".into(), direction_world: Vector3::zeros(), intensity_rgb: [0.2, 0.2, 0.2] },
    ]
}

/// Plans a scene of `domain` with at most `max_objects` objects drawn from `pool` (category names).
pub fn plan(domain: Domain, rng: Rng, catalog: &Catalog, pool: &[String], max_objects: usize) -> LayoutPlan {
    let mut b = Builder {
        rng,
        catalog,
        pool: pool.to_vec(),
        fixtures: Vec::new(),
        placements: Vec::new(),
        max_objects,
    };
    let floor_color = [0.55, 0.55, 0.52];
    b.fixture("floor".into(), [0.0, 0.0, -0.05], [6.0, 6.0, 0.1], floor_color);
    match domain {
        Domain::Supermarket => supermarket(&mut b),
        Domain::Household => household(&mut b),
        Domain::Logistics => logistics(&mut b),
    }
    let key = b.rng.rangef(0.8, 1.2);
    let lights = lights(&mut b.rng, key);
    LayoutPlan { fixtures: b.fixtures, placements: b.placements, workspace: SCENE_WORKSPACE, lights }
}

fn supermarket(b: &mut Builder<'_>) {
    use Domain::Supermarket;
    let n_shelves = 2 + b.rng.below(4); // 2..=5
    let (width, depth) = (b.rng.range(1.0, 1.4), b.rng.range(0.35, 0.45));
    let shelf_color = [b.rng.rangef(0.6, 0.9), b.rng.rangef(0.6, 0.9), b.rng.rangef(0.6, 0.9)];
    let height = 0.3 + 0.32 * n_shelves as f64;
    let board = 0.02;
    b.fixture(
        "shelf/back".into(),
        [0.0, depth / 2.0 + 0.01, height / 2.0],
        [width, 0.02, height],
        shelf_color,
    );
    for (k, s) in [-1.0, 1.0].into_iter().enumerate() {
        b.fixture(
            format!("shelf/side{k}"),
            [s * (width / 2.0 + 0.01), 0.0, height / 2.0],
            [0.02, depth, height],
            shelf_color,
        );
    }
    let mut tops = Vec::new();
    for i in 0..n_shelves {
        let z = 0.12 + i as f64 * (height - 0.12) / n_shelves as f64;
        b.fixture(format!("shelf/board{i}"), [0.0, 0.0, z - board / 2.0], [width, depth, board], shelf_color);
        tops.push(z);
    }
    // Facings: one product per shelf segment, repeated side by side, one or two rows deep.
    let per_shelf = (b.max_objects * 3 / 4 / n_shelves).max(2);
    for (i, &top) in tops.iter().enumerate() {
        let clearance = if i + 1 < tops.len() { tops[i + 1] - top - board - 0.01 } else { 0.5 };
        let mut x = -width / 2.0 + 0.02;
        let mut placed = 0;
        while x < width / 2.0 - 0.05 && placed < per_shelf && !b.full() {
            let cat = b.pick_category(&[Supermarket]);
            let Some(model) = b.model(&cat) else { break };
            let ext = upright_extent(model.size_m);
            if ext[2] > clearance || ext[1] > depth {
                x += 0.03;
                continue;
            }
            let facings = 1 + b.rng.below(4);
            let rows = if 2.0 * ext[1] + 0.02 < depth { 1 + b.rng.below(2) } else { 1 };
            let gap = b.rng.range(0.004, 0.015);
            for _ in 0..facings {
                if x + ext[0] > width / 2.0 - 0.01 {
                    break;
                }
                for r in 0..rows {
                    let y = -depth / 2.0 + ext[1] / 2.0 + 0.01 + r as f64 * (ext[1] + 0.01);
                    if b.rng.chance(0.12) {
                        continue; // missing from the facing
                    }
                    let round = matches!(
                        model.symmetry.group(),
                        SymmetryGroup::Cone(_) | SymmetryGroup::Cylinder(_) | SymmetryGroup::Any
                    );
                    if !round && b.rng.chance(0.1) && ext[2] + 0.01 < depth && ext[1] < clearance {
                        // Tipped over backwards: lying with its top towards the back of the shelf.
                        // Only for products that do not roll (rapier has no rolling resistance).
                        let rot = Rotation3::from_axis_angle(&Vector3::x_axis(), -FRAC_PI_2) * upright(0.0);
                        let y = -depth / 2.0 + ext[2] / 2.0 + 0.01;
                        b.place(model.clone(), rot, [x + ext[0] / 2.0, y, top + ext[1] / 2.0 + 0.01]);
                    } else {
                        let yaw = b.rng.range(-0.08, 0.08);
                        b.place(
                            model.clone(),
                            upright(yaw),
                            [x + ext[0] / 2.0, y, top + ext[2] / 2.0 + 0.004],
                        );
                    }
                    placed += 1;
                }
                x += ext[0] + gap;
            }
            x += 0.02;
        }
    }
    // End cap: a low table beside the unit with a few products.
    let cap_x = width / 2.0 + 0.35;
    b.fixture("endcap/top".into(), [cap_x, -0.1, 0.5], [0.5, 0.5, 0.03], shelf_color);
    for (k, (sx, sy)) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)].into_iter().enumerate() {
        b.fixture(
            format!("endcap/leg{k}"),
            [cap_x + sx * 0.22, -0.1 + sy * 0.22, 0.2425],
            [0.03, 0.03, 0.485],
            shelf_color,
        );
    }
    let n_cap = 3 + b.rng.below(3);
    b.scatter_on(n_cap, [cap_x - 0.22, -0.32], [cap_x + 0.22, 0.12], 0.515, &[Supermarket]);
    // A basket on the floor in front of the unit with loose items.
    let (bx, by) = (b.rng.range(-0.4, 0.4), -0.65);
    b.open_box("basket", [bx, by], 0.0, [0.45, 0.32, 0.22], 0.01, [0.8, 0.1, 0.1]);
    let n_basket = 3 + b.rng.below(3);
    b.pile(n_basket, [bx - 0.2, by - 0.14], [bx + 0.2, by + 0.14], 0.05, &[Supermarket]);
}

fn household(b: &mut Builder<'_>) {
    use Domain::{Household, Supermarket};
    let wood = [b.rng.rangef(0.4, 0.7), b.rng.rangef(0.3, 0.5), b.rng.rangef(0.2, 0.35)];
    let cab_color = [b.rng.rangef(0.7, 0.95), b.rng.rangef(0.7, 0.95), b.rng.rangef(0.7, 0.95)];
    // Counter on a cabinet along the back (y > 0). Cabinet: top, sides, back, bottom, and a middle
    // divider; a drawer in the upper half of the left bay and a door on the right bay.
    let (cw, cd, ch) = (1.2, 0.6, 0.9);
    let cy = 0.8;
    b.fixture("counter/top".into(), [0.0, cy, ch + 0.02], [cw + 0.04, cd + 0.04, 0.04], [0.3, 0.3, 0.32]);
    let body =
        b.fixture("cabinet/back".into(), [0.0, cy + cd / 2.0 - 0.01, ch / 2.0], [cw, 0.02, ch], cab_color);
    for (k, s) in [-1.0, 1.0].into_iter().enumerate() {
        b.fixture(
            format!("cabinet/side{k}"),
            [s * (cw / 2.0 - 0.01), cy, ch / 2.0],
            [0.02, cd, ch],
            cab_color,
        );
    }
    b.fixture("cabinet/bottom".into(), [0.0, cy, 0.06], [cw, cd, 0.02], cab_color);
    b.fixture("cabinet/divider".into(), [0.0, cy, ch / 2.0], [0.02, cd, ch], cab_color);
    b.fixture(
        "cabinet/shelf".into(),
        [-cw / 4.0, cy, ch * 0.55],
        [cw / 2.0 - 0.04, cd - 0.04, 0.02],
        cab_color,
    );
    // Drawer: a solid box sliding along −y, opened 5–20 cm.
    let open = b.rng.range(0.05, 0.2);
    let drawer_size = [cw / 2.0 - 0.05, cd - 0.06, ch * 0.3];
    let drawer_center = [-cw / 4.0, cy - open + 0.01, ch * 0.55 + 0.01 + drawer_size[2] / 2.0];
    let drawer = b.fixture("cabinet/drawer".into(), drawer_center, drawer_size, wood);
    b.fixtures[drawer].joint = Some(JointInput {
        prismatic: true,
        parent: body,
        axis_world: -Vector3::y(),
        anchor_world_m: Vector3::from(drawer_center),
        limits: [-open, 0.35 - open],
    });
    // Door: a panel hinged on the right outer edge, ajar by 10–60°.
    let ajar = b.rng.range(10f64, 60.0).to_radians();
    let (door_w, door_h) = (cw / 2.0 - 0.03, ch - 0.12);
    let hinge = Vector3::new(cw / 2.0, cy - cd / 2.0 - 0.012, 0.08 + door_h / 2.0);
    let closed_center = Vector3::new(cw / 2.0 - door_w / 2.0, hinge.y, hinge.z);
    let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), ajar);
    let door_center = hinge + rot * (closed_center - hinge);
    b.fixtures.push(PlannedFixture {
        name: "cabinet/door".into(),
        world_from_fixture: Pose::new(rot, door_center),
        size_m: Vector3::new(door_w, 0.02, door_h),
        color_rgba: [wood[0], wood[1], wood[2], 1.0],
        joint: Some(JointInput {
            prismatic: false,
            parent: body,
            axis_world: Vector3::z(),
            anchor_world_m: hinge,
            limits: [-ajar, 1.7 - ajar],
        }),
    });
    // Dining table in front.
    let (tx, ty, tl, tw, th) =
        (b.rng.range(-0.3, 0.3), -0.3, b.rng.range(0.9, 1.3), b.rng.range(0.6, 0.8), 0.75);
    b.fixture("table/top".into(), [tx, ty, th - 0.02], [tl, tw, 0.04], wood);
    for (k, (sx, sy)) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)].into_iter().enumerate() {
        b.fixture(
            format!("table/leg{k}"),
            [tx + sx * (tl / 2.0 - 0.04), ty + sy * (tw / 2.0 - 0.04), (th - 0.04) / 2.0],
            [0.05, 0.05, th - 0.04],
            wood,
        );
    }
    let n_table = b.max_objects * 3 / 5;
    let n_counter = b.max_objects - n_table;
    b.scatter_on(
        n_table,
        [tx - tl / 2.0 + 0.05, ty - tw / 2.0 + 0.05],
        [tx + tl / 2.0 - 0.05, ty + tw / 2.0 - 0.05],
        th,
        &[Household, Supermarket],
    );
    b.scatter_on(
        n_counter,
        [-cw / 2.0 + 0.04, cy - cd / 2.0 + 0.04],
        [cw / 2.0 - 0.04, cy + cd / 2.0 - 0.06],
        ch + 0.04,
        &[Household, Supermarket],
    );
}

fn logistics(b: &mut Builder<'_>) {
    use Domain::{Logistics, Supermarket};
    let wood = [0.72, 0.58, 0.4];
    // Pallet (EUR size) with stacked shipping boxes in a grid, 1–3 layers.
    let (px, py) = (-0.8, 0.2);
    b.fixture("pallet/deck".into(), [px, py, 0.13], [1.2, 0.8, 0.03], wood);
    for (k, y) in [-0.35, 0.0, 0.35].into_iter().enumerate() {
        b.fixture(format!("pallet/block{k}"), [px, py + y, 0.0575], [1.2, 0.1, 0.115], wood);
    }
    let box_cat = if b.pool.iter().any(|c| c == "shipping_box") {
        "shipping_box".to_owned()
    } else {
        b.pick_category(&[Logistics])
    };
    let layers = 1 + b.rng.below(3);
    let mut z = 0.145;
    'layers: for _ in 0..layers {
        let Some(model) = b.model(&box_cat) else { break };
        // Boxes of one layer share a size; lying on their largest face.
        let ext = [f64::from(model.size_m[0]), f64::from(model.size_m[2]), f64::from(model.size_m[1])];
        let nx = ((1.15 / (ext[0] + 0.01)).floor() as usize).clamp(1, 4);
        let ny = ((0.75 / (ext[1] + 0.01)).floor() as usize).clamp(1, 3);
        for i in 0..nx {
            for j in 0..ny {
                if b.full() {
                    break 'layers;
                }
                let x = px - (nx as f64 - 1.0) / 2.0 * (ext[0] + 0.01) + i as f64 * (ext[0] + 0.01);
                let y = py - (ny as f64 - 1.0) / 2.0 * (ext[1] + 0.01) + j as f64 * (ext[1] + 0.01);
                let yaw = b.rng.range(-0.03, 0.03);
                b.place(model.clone(), upright(yaw), [x, y, z + ext[2] / 2.0 + 0.003]);
            }
        }
        z += ext[2] + 0.006;
    }
    // A tote with mixed items.
    let (tx, ty) = (0.5, 0.5);
    b.open_box("tote", [tx, ty], 0.0, [0.6, 0.4, 0.25], 0.012, [0.1, 0.3, 0.7]);
    let n_tote = 4 + b.rng.below(3);
    b.pile(n_tote, [tx - 0.26, ty - 0.16], [tx + 0.26, ty + 0.16], 0.03, &[Logistics, Supermarket]);
    // A bin-picking pile in a larger bin.
    let (bx, by) = (0.5, -0.4);
    b.open_box("bin", [bx, by], 0.0, [0.7, 0.5, 0.2], 0.012, [0.3, 0.3, 0.32]);
    let n_pile = 6 + b.rng.below(5);
    b.pile(n_pile, [bx - 0.3, by - 0.2], [bx + 0.3, by + 0.2], 0.03, &[Logistics, Supermarket]);
    // A conveyor segment: belt on legs with side rails, items spaced along it.
    let (cx, cy, cz) = (-0.8, -0.7, 0.75);
    b.fixture("conveyor/belt".into(), [cx, cy, cz - 0.02], [1.6, 0.45, 0.04], [0.15, 0.15, 0.15]);
    for (k, s) in [-1.0, 1.0].into_iter().enumerate() {
        b.fixture(
            format!("conveyor/rail{k}"),
            [cx, cy + s * 0.235, cz + 0.03],
            [1.6, 0.02, 0.06],
            [0.6, 0.6, 0.62],
        );
        b.fixture(
            format!("conveyor/leg{k}"),
            [cx + s * 0.7, cy, (cz - 0.04) / 2.0],
            [0.06, 0.4, cz - 0.04],
            [0.6, 0.6, 0.62],
        );
    }
    let n_conv = 3 + b.rng.below(3);
    b.scatter_on(n_conv, [cx - 0.75, cy - 0.18], [cx + 0.75, cy + 0.18], cz, &[Logistics]);
}

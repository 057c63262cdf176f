//! The three domain layouts. Each turns a seeded generator and a pool of categories into fixtures
//! (static, or articulated with a joint) and object placements above their supports, ready to settle.
//!
//! World frame: z up, floor at z = 0. An object standing upright has its y axis along world z:
//! `world_from_object = R_z(yaw) · R_x(90°)`, so its front (+z) faces world −y, where cameras stand.
//!
//! - **supermarket**: a shelving unit (2–5 shelves) with products in facings (same product side by
//!   side, one or two deep, some missing, some fallen), an end cap table, a basket on the floor, and
//!   in scenes of 20 objects or more a produce crate on a stand and a bargain bin; where the suite
//!   asks for it (`fridge = true`, the articulated suite), a reach-in cooler with stocked shelves
//!   and its door (revolute joint) opened.
//! - **household**: a kitchen counter on a cabinet with an articulated drawer (an open tray on a
//!   prismatic joint, pulled out) and door (revolute joint), and a dining table; clutter of dishes,
//!   food, cutlery, tools and everyday objects on the table and counter, things in the drawer and,
//!   in scenes of 20 objects or more, in the cabinet bay behind the opened door.
//! - **logistics**: a tote and a bin filled by random drops (bin picking), a conveyor segment with
//!   parcels and items on any face, and a pallet with stacked shipping boxes and parcels thrown on top.
//!
//! Pose distributions, declared (`posebench scenes … --poses` measures what they give after
//! settling; `reports/scenes.md` has the figures). "Dropped" is a uniformly random orientation
//! (Shoemake) let fall from just above the support or the item below, so it comes to rest in one
//! of its stable poses. "Lies canonically" is a model whose y side is its shortest (plates, boards,
//! books, cutlery, tools, pens, phones): its canonical pose is already lying.
//!
//! | where | how objects are set down |
//! |---|---|
//! | supermarket shelves | standing in facings (yaw ±4.6°); 12 % of slots empty; 10 % of non-round products tipped over backwards; 10 % fallen sideways in the slot, axis along the shelf depth |
//! | supermarket end cap | 70 % standing, 30 % fallen on a side (lying things lie) |
//! | supermarket cooler | standing (yaw ±8.6°), 2–3 per level, side by side near the front |
//! | supermarket basket, produce crate, bargain bin | dropped (crate: produce of the pool, 80 %) |
//! | household table, counter, cabinet bay | lying things: 80 % lying with any heading, 20 % dropped; others: 45 % standing, 30 % on a side (a quarter turn about object x or z), 10 % upside down, 15 % dropped; any heading |
//! | household drawer | dropped (cutlery, tools and small things of the pool, 80 %) |
//! | logistics tote, bin | dropped |
//! | logistics conveyor | any face down with any heading: standing 1/6, upside down 1/6, on a side 1/2, dropped 1/6 |
//! | logistics pallet | shipping boxes on their largest face in a grid, 1–3 layers; 2–3 parcels dropped on top |
//!
//! Cameras (`posebench_render::views`) look at these places; a camera that sees fewer than three
//! objects of its place after settling is not used.

use crate::catalog::parts::{DOOR_THICKNESS_M, PartKind};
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
    /// Part of the rigid body of this earlier fixture (a drawer's walls).
    pub attached_to: Option<usize>,
}

/// An object to drop.
#[derive(Clone, Debug)]
pub struct Placement {
    /// The model.
    pub model: ObjectModel,
    /// Initial pose.
    pub world_from_object: Pose,
    /// A part of this fixture's rigid body (index; a drawer's front, a door's panel): it moves with
    /// the fixture on its joint instead of settling freely.
    pub attached_to: Option<usize>,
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

/// How far a household drawer runs out of its cabinet at most, m (of its 54 cm depth).
pub const DRAWER_TRAVEL_M: f64 = 0.48;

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
    /// The variants of the articulated fixtures' parts.
    parts_rng: Rng,
    catalog: &'a Catalog,
    pool: Vec<String>,
    fixtures: Vec<PlannedFixture>,
    placements: Vec<Placement>,
    max_objects: usize,
    /// Categories this scene owes the suite (category-balanced suites; see [`crate::balance`]): drawn
    /// before the layout's own choice wherever one fits, one entry struck per object placed.
    owed: Vec<String>,
    /// Where the next owed draw starts (a draw that does not fit moves on to the next entry).
    owed_cursor: usize,
    /// A category-balanced suite's scene (it owed something at the start).
    balanced: bool,
    /// Owed draws since the last placement: after a whole round of them without one, the slot
    /// takes the layout's own choice instead.
    owed_misses: usize,
}

/// How an object is set on a support (see the module's table).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Rest {
    /// In its canonical pose: y up (standing; flat and elongated things lie in theirs).
    Upright,
    /// Fallen on its side: a quarter turn about a horizontal object axis (x or z, either sign).
    OnSide,
    /// Upside down: y down.
    UpsideDown,
    /// Dropped with a uniformly random orientation from just above the support.
    Dropped,
}

/// World-frame half extents of an object of object-frame `size` turned by `r`.
fn world_half_extent(r: &Rotation3<f64>, size: [f32; 3]) -> [f64; 3] {
    let m = r.matrix();
    [0, 1, 2].map(|i| (0..3).map(|k| m[(i, k)].abs() * f64::from(size[k]) / 2.0).sum())
}

/// Whether a model's canonical pose already lies (its y side is its shortest: plates, boards,
/// books, cutlery, tools, pens): such things are set down y up, and fall no further.
fn lies_canonically(model: &ObjectModel) -> bool {
    model.size_m[1] <= model.size_m[0].min(model.size_m[2])
}

impl Builder<'_> {
    fn fixture(&mut self, name: String, center: [f64; 3], size: [f64; 3], color: [f32; 3]) -> usize {
        self.fixtures.push(PlannedFixture {
            name,
            world_from_fixture: Pose::new(Rotation3::identity(), Vector3::from(center)),
            size_m: Vector3::from(size),
            color_rgba: [color[0], color[1], color[2], 1.0],
            joint: None,
            attached_to: None,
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

    /// A model of an articulated fixture's part (`drawer_front`, `cabinet_door`, `fridge_door`).
    fn part_model(&mut self, kind: PartKind) -> ObjectModel {
        let variant = self.parts_rng.next_u64() % 100_000;
        self.catalog.part(kind, variant)
    }

    /// Places `model` as a part of fixture `fixture`'s rigid body (an object of the scene, but not
    /// one of its `max_objects`: a drawer has its front however full the scene is).
    fn attach(&mut self, model: ObjectModel, rotation: Rotation3<f64>, center: [f64; 3], fixture: usize) {
        self.placements.push(Placement {
            model,
            world_from_object: Pose::new(rotation, Vector3::from(center)),
            attached_to: Some(fixture),
        });
    }

    /// Hangs `door` (a part in the cabinet door's frame: hinge along its +x edge) on a revolute
    /// joint of fixture `body` about the vertical through `hinge` (the panel's right edge at its
    /// mid-thickness; shut, its front faces −y), opened by `ajar` rad; it opens to 1.7 rad. The
    /// joint's body is a 1 cm block inside the panel; the panel, an evaluated object, is the rest of
    /// that body.
    fn hang_door(
        &mut self,
        name: &str,
        door: ObjectModel,
        hinge: Vector3<f64>,
        ajar: f64,
        body: usize,
        color: [f32; 3],
    ) {
        let [door_w, _, door_d] = door.size_m.map(f64::from);
        let closed_panel = Vector3::new(hinge.x - door_w / 2.0, hinge.y, hinge.z);
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), ajar);
        let panel_center = hinge + rot * (closed_panel - hinge);
        // The object's origin is its box's centre: half the handle's depth in front of the panel's.
        let door_center =
            hinge + rot * (closed_panel - Vector3::y() * (door_d - DOOR_THICKNESS_M) / 2.0 - hinge);
        self.fixtures.push(PlannedFixture {
            name: name.into(),
            world_from_fixture: Pose::new(rot, panel_center),
            size_m: Vector3::new(0.01, 0.01, 0.01),
            color_rgba: [color[0], color[1], color[2], 1.0],
            joint: Some(JointInput {
                prismatic: false,
                parent: body,
                axis_world: Vector3::z(),
                anchor_world_m: hinge,
                limits: [-ajar, 1.7 - ajar],
            }),
            attached_to: None,
        });
        let door_fixture = self.fixtures.len() - 1;
        self.attach(door, rot * upright(0.0), door_center.into(), door_fixture);
    }

    /// Free objects placed so far (a fixture's parts are not among the scene's `max_objects`).
    fn placed(&self) -> usize {
        self.placements.iter().filter(|p| p.attached_to.is_none()).count()
    }

    fn full(&self) -> bool {
        self.placed() >= self.max_objects
    }

    fn model(&mut self, category: &str) -> Option<ObjectModel> {
        let variant = self.rng.next_u64() % 100_000;
        self.catalog.model(category, variant).ok()
    }

    /// The next owed category that `admit` accepts, unless a whole round of owed draws has gone by
    /// without a placement. No randomness is used: a suite without owed categories draws exactly
    /// as before.
    fn next_owed(&mut self, admit: &dyn Fn(&str) -> bool) -> Option<String> {
        let admitted: Vec<&String> = self.owed.iter().filter(|c| admit(c)).collect();
        if admitted.is_empty() || self.owed_misses >= admitted.len() {
            return None;
        }
        let c = admitted[self.owed_cursor % admitted.len()].clone();
        self.owed_cursor += 1;
        self.owed_misses += 1;
        Some(c)
    }

    fn pick_category(&mut self, prefer: &[Domain]) -> String {
        if let Some(c) = self.next_owed(&|_| true) {
            return c;
        }
        let preferred: Vec<String> = self
            .pool
            .iter()
            .filter(|c| self.catalog.category_names().iter().any(|(n, d, _)| n == *c && prefer.contains(d)))
            .cloned()
            .collect();
        let from = if preferred.is_empty() || self.rng.chance(0.15) { self.pool.clone() } else { preferred };
        self.rng.pick(&from).clone()
    }

    /// A category from `names` that the pool holds (mostly), else one of the preferred domains.
    fn pick_named(&mut self, names: &[&str], prefer: &[Domain]) -> String {
        if let Some(c) = self.next_owed(&|c| names.contains(&c)) {
            return c;
        }
        let named: Vec<String> = self.pool.iter().filter(|c| names.contains(&c.as_str())).cloned().collect();
        if named.is_empty() || self.rng.chance(0.2) {
            self.pick_category(prefer)
        } else {
            self.rng.pick(&named).clone()
        }
    }

    fn place(&mut self, model: ObjectModel, rotation: Rotation3<f64>, center: [f64; 3]) {
        if !self.full() {
            if let Some(k) = self.owed.iter().position(|c| *c == model.category) {
                self.owed.remove(k);
                self.owed_misses = 0;
            }
            self.placements.push(Placement {
                model,
                world_from_object: Pose::new(rotation, Vector3::from(center)),
                attached_to: None,
            });
        }
    }

    /// The orientation for `rest` with heading `yaw`.
    fn rest_rotation(&mut self, rest: Rest, yaw: f64) -> Rotation3<f64> {
        match rest {
            Rest::Upright => upright(yaw),
            Rest::UpsideDown => upright(yaw) * Rotation3::from_axis_angle(&Vector3::z_axis(), PI),
            Rest::OnSide => {
                let axis = if self.rng.chance(0.5) { Vector3::x_axis() } else { Vector3::z_axis() };
                let sign = if self.rng.chance(0.5) { 1.0 } else { -1.0 };
                upright(yaw) * Rotation3::from_axis_angle(&axis, sign * FRAC_PI_2)
            }
            Rest::Dropped => random_rotation(&mut self.rng),
        }
    }

    /// Drops `n` objects with random orientations into the open container whose inner floor is
    /// `[lo, hi]` (x, y) at height `z0`: one stack per cell of a grid over the floor, each item just
    /// above the one before, so nothing starts interpenetrating and nothing falls far. Only items
    /// whose longest side fits the floor's shorter side (with room) are drawn.
    fn pile(
        &mut self,
        n: usize,
        lo: [f64; 2],
        hi: [f64; 2],
        z0: f64,
        pick: &mut dyn FnMut(&mut Self) -> String,
    ) {
        let (l, w) = (hi[0] - lo[0], hi[1] - lo[1]);
        let cell = (l.min(w) / 2.0).clamp(0.1, 0.2);
        let (nx, ny) = (((l / cell).floor() as usize).max(1), ((w / cell).floor() as usize).max(1));
        let (cx, cy) = (l / nx as f64, w / ny as f64);
        let mut tops = vec![z0; nx * ny];
        for k in 0..n {
            if self.full() {
                return;
            }
            let fitting = (0..8).find_map(|_| {
                let cat = pick(self);
                let model = self.model(&cat)?;
                let longest = f64::from(model.size_m.iter().copied().fold(0.0f32, f32::max));
                (longest <= 0.8 * l.min(w)).then_some(model)
            });
            let Some(model) = fitting else { continue };
            let q = random_rotation(&mut self.rng);
            let ext = world_half_extent(&q, model.size_m);
            let c = k % tops.len();
            let (i, j) = (c % nx, c / nx);
            // The centre stays far enough from the walls for the item's footprint.
            let clamp = |v: f64, a: f64, b: f64, e: f64| {
                if b - a > 2.0 * e { v.clamp(a + e, b - e) } else { (a + b) / 2.0 }
            };
            let x = clamp(lo[0] + cx * (i as f64 + self.rng.range(0.3, 0.7)), lo[0], hi[0], ext[0] + 0.005);
            let y = clamp(lo[1] + cy * (j as f64 + self.rng.range(0.3, 0.7)), lo[1], hi[1], ext[1] + 0.005);
            let z = tops[c] + ext[2] + 0.005;
            tops[c] = z + ext[2] + 0.005;
            self.place(model, q, [x, y, z]);
        }
    }

    /// One item for a surface: a category of `prefer`, a model of it, its rest as `rest` chooses,
    /// any heading; the rotation and its world half extents.
    fn draw_at_rest(
        &mut self,
        prefer: &[Domain],
        rest: &mut dyn FnMut(&mut Rng, &ObjectModel) -> Rest,
    ) -> Option<(ObjectModel, Rotation3<f64>, [f64; 3], Rest)> {
        let cat = self.pick_category(prefer);
        let model = self.model(&cat)?;
        let how = rest(&mut self.rng, &model);
        let yaw = self.rng.range(-PI, PI);
        let q = self.rest_rotation(how, yaw);
        let ext = world_half_extent(&q, model.size_m);
        Some((model, q, ext, how))
    }

    /// Sets `n` objects on a surface `[lo, hi]` (x, y) at `top_z`, one per cell of a grid with
    /// jitter, each at rest as `rest` chooses for it (given the model); flat and elongated things
    /// lie in their canonical pose with any heading unless `rest` says they are dropped. A
    /// category-balanced suite sets them down freely instead ([`Builder::scatter_free`]).
    fn scatter_on(
        &mut self,
        n: usize,
        lo: [f64; 2],
        hi: [f64; 2],
        top_z: f64,
        prefer: &[Domain],
        rest: &mut dyn FnMut(&mut Rng, &ObjectModel) -> Rest,
    ) {
        if self.balanced {
            return self.scatter_free(n, lo, hi, top_z, prefer, rest);
        }
        let cols = ((n as f64).sqrt().ceil() as usize).max(1);
        let rows = n.div_ceil(cols);
        let (cw, ch) = ((hi[0] - lo[0]) / cols as f64, (hi[1] - lo[1]) / rows as f64);
        for k in 0..n {
            if self.full() {
                return;
            }
            // Draw until something fits its cell (a few tries), so nothing starts interpenetrating.
            let fitting = (0..6).find_map(|_| {
                let (model, q, ext, how) = self.draw_at_rest(prefer, rest)?;
                let radius = (ext[0].powi(2) + ext[1].powi(2)).sqrt();
                (radius <= 0.5 * cw.min(ch)).then_some((model, q, ext, radius, how))
            });
            let Some((model, q, ext, radius, how)) = fitting else { continue };
            let (i, j) = (k % cols, k / cols);
            let slack = [(cw / 2.0 - radius).max(0.0), (ch / 2.0 - radius).max(0.0)];
            let x = lo[0] + cw * (i as f64 + 0.5) + self.rng.range(-slack[0], slack[0] + 1e-9);
            let y = lo[1] + ch * (j as f64 + 0.5) + self.rng.range(-slack[1], slack[1] + 1e-9);
            let drop = if how == Rest::Dropped { 0.02 } else { 0.005 };
            self.place(model, q, [x, y, top_z + ext[2] + drop]);
        }
    }

    /// [`Builder::scatter_on`] without a grid: the `n` items are drawn first, then set down largest
    /// footprint first, each at a random spot of the surface where its footprint (the world box of
    /// its rotated model, 5 mm apart) overlaps none set down before (48 spots tried). An item that
    /// finds no room is replaced by a new draw, once. So a plate or a pot finds room beside small
    /// things instead of needing a grid cell of its size.
    fn scatter_free(
        &mut self,
        n: usize,
        lo: [f64; 2],
        hi: [f64; 2],
        top_z: f64,
        prefer: &[Domain],
        rest: &mut dyn FnMut(&mut Rng, &ObjectModel) -> Rest,
    ) {
        const GAP: f64 = 0.005;
        let n = n.min(self.max_objects.saturating_sub(self.placed()));
        let mut items: Vec<_> = (0..n).filter_map(|_| self.draw_at_rest(prefer, rest)).collect();
        items.sort_by(|a, b| (b.2[0] * b.2[1]).total_cmp(&(a.2[0] * a.2[1])));
        let mut taken: Vec<([f64; 2], [f64; 2])> = Vec::new(); // centre, half extent
        let spot = |rng: &mut Rng, ext: &[f64; 3], taken: &[([f64; 2], [f64; 2])]| {
            let (ex, ey) = (ext[0] + GAP / 2.0, ext[1] + GAP / 2.0);
            if 2.0 * ex > hi[0] - lo[0] || 2.0 * ey > hi[1] - lo[1] {
                return None;
            }
            (0..48).find_map(|_| {
                let c = [rng.range(lo[0] + ex, hi[0] - ex), rng.range(lo[1] + ey, hi[1] - ey)];
                let free = taken
                    .iter()
                    .all(|(o, e)| (c[0] - o[0]).abs() >= ex + e[0] || (c[1] - o[1]).abs() >= ey + e[1]);
                free.then_some((c, [ex, ey]))
            })
        };
        for item in items {
            let mut found = spot(&mut self.rng, &item.2, &taken).map(|s| (item.clone(), s));
            if found.is_none() {
                found = self
                    .draw_at_rest(prefer, rest)
                    .and_then(|it| spot(&mut self.rng, &it.2, &taken).map(|s| (it, s)));
            }
            let Some(((model, q, ext, how), (c, half))) = found else { continue };
            taken.push((c, half));
            let drop = if how == Rest::Dropped { 0.02 } else { 0.005 };
            self.place(model, q, [c[0], c[1], top_z + ext[2] + drop]);
        }
    }
}

/// Household tables and counters: flat and elongated things lie (one in five dropped any way);
/// the rest stand 45 %, lie on their side 30 %, stand upside down 10 % (cups, bowls and jars put
/// away), are dropped 15 %.
fn household_rest(rng: &mut Rng, model: &ObjectModel) -> Rest {
    if lies_canonically(model) {
        return if rng.chance(0.2) { Rest::Dropped } else { Rest::Upright };
    }
    let u = rng.unit();
    if u < 0.45 {
        Rest::Upright
    } else if u < 0.75 {
        Rest::OnSide
    } else if u < 0.85 {
        Rest::UpsideDown
    } else {
        Rest::Dropped
    }
}

/// Parcels and loose items on a conveyor: any face down, any heading.
fn conveyor_rest(rng: &mut Rng, _model: &ObjectModel) -> Rest {
    match rng.below(6) {
        0 => Rest::Upright,
        1 => Rest::UpsideDown,
        2..=4 => Rest::OnSide,
        _ => Rest::Dropped,
    }
}

/// Products on an end-cap table: mostly standing, some fallen.
fn display_rest(rng: &mut Rng, model: &ObjectModel) -> Rest {
    if lies_canonically(model) || rng.chance(0.7) { Rest::Upright } else { Rest::OnSide }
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

/// Linear RGB of a black body at `kelvin` (2 500–10 000 K) as a camera with half-way white
/// balance sees it: a fit to the Planckian locus through sRGB primaries (Tanner Helland's,
/// linearised), normalised to unit luminance, then mixed half-way towards white.
pub fn kelvin_rgb(kelvin: f32) -> [f32; 3] {
    let t = kelvin / 100.0;
    let srgb = |x: f32| (x / 255.0).clamp(0.0, 1.0);
    let r = if t <= 66.0 { 1.0 } else { srgb(329.698_73 * (t - 60.0).powf(-0.133_204_76)) };
    let g = if t <= 66.0 {
        srgb(99.470_8 * t.ln() - 161.119_57)
    } else {
        srgb(288.122_16 * (t - 60.0).powf(-0.075_514_846))
    };
    let b = if t >= 66.0 {
        1.0
    } else if t <= 19.0 {
        0.0
    } else {
        srgb(138.517_73 * (t - 10.0).ln() - 305.044_8)
    };
    let lin = |c: f32| if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) };
    let (r, g, b) = (lin(r), lin(g), lin(b));
    let y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
    [0.5 + 0.5 * r / y, 0.5 + 0.5 * g / y, 0.5 + 0.5 * b / y]
}

/// The scene's lights, drawn per scene (documented ranges):
/// - **key** (directional, casts the shadow): azimuth ±0.8 rad about the camera side (−y), elevation
///   0.6–1.1 rad, strength `key_strength` (0.8–1.2 from the caller) × 0.75–1.15, colour temperature
///   3 000–6 500 K (warm indoor to daylight);
/// - **fill** (directional, no shadow): from a random azimuth opposite the key's ±0.9 rad, elevation
///   0.3–0.9 rad, strength 0.15–0.45, 4 000–7 500 K;
/// - **ambient**: 0.06–0.22, tinted halfway towards the key's colour.
fn lights(rng: &mut Rng, key_strength: f32) -> Vec<Light> {
    let az = rng.range(-0.8, 0.8);
    let el = rng.range(0.6, 1.1);
    let key = Vector3::new(az.sin() * el.cos(), el.cos() * az.cos(), -el.sin()).normalize();
    let key_rgb = kelvin_rgb(rng.rangef(3000.0, 6500.0));
    let k = key_strength * rng.rangef(0.75, 1.15);
    let faz = az + PI + rng.range(-0.9, 0.9);
    let fel = rng.range(0.3, 0.9);
    let fill = Vector3::new(faz.sin() * fel.cos(), fel.cos() * faz.cos(), -fel.sin()).normalize();
    let fill_rgb = kelvin_rgb(rng.rangef(4000.0, 7500.0));
    let f = rng.rangef(0.15, 0.45);
    let a = rng.rangef(0.06, 0.22);
    let tint = |c: f32| a * (0.5 + 0.5 * c);
    vec![
        Light { role: "key".into(), direction_world: key, intensity_rgb: key_rgb.map(|c| c * k) },
        Light { role: "fill".into(), direction_world: fill, intensity_rgb: fill_rgb.map(|c| c * f) },
        Light {
            role: "ambient".into(),
            direction_world: Vector3::zeros(),
            intensity_rgb: [tint(key_rgb[0]), tint(key_rgb[1]), tint(key_rgb[2])],
        },
    ]
}

/// Plans a scene of `domain` with at most `max_objects` objects drawn from `pool` (category names),
/// the `owed` categories first wherever they fit (empty: the layout's own draws only).
pub fn plan(
    domain: Domain,
    rng: Rng,
    catalog: &Catalog,
    pool: &[String],
    owed: &[String],
    max_objects: usize,
    fridge: bool,
) -> LayoutPlan {
    // The parts' variants come from a stream of their own, split off without advancing the
    // layout's: adding them left every other draw of a scene as it was.
    let parts_rng = Rng::new(rng.clone().next_u64() ^ 0x7061_7274_735f_7631);
    let mut b = Builder {
        rng,
        parts_rng,
        catalog,
        pool: pool.to_vec(),
        fixtures: Vec::new(),
        placements: Vec::new(),
        max_objects,
        owed: owed.iter().filter(|c| pool.contains(c)).cloned().collect(),
        owed_cursor: 0,
        owed_misses: 0,
        balanced: !owed.is_empty(),
    };
    // Largest first: a big item finds a free spot on a surface while it is still empty, and small
    // ones fit in what is left.
    let footprint = |c: &String| {
        catalog.model(c, 0).map_or(0.0, |m| {
            let mut s = m.size_m;
            s.sort_by(f32::total_cmp);
            s[1] * s[2]
        })
    };
    let mut keyed: Vec<(f32, String)> = b.owed.drain(..).map(|c| (footprint(&c), c)).collect();
    keyed.sort_by(|a, b| b.0.total_cmp(&a.0));
    b.owed = keyed.into_iter().map(|(_, c)| c).collect();
    let floor_color = [0.55, 0.55, 0.52];
    b.fixture("floor".into(), [0.0, 0.0, -0.05], [6.0, 6.0, 0.1], floor_color);
    match domain {
        Domain::Supermarket => supermarket(&mut b, fridge),
        Domain::Household => household(&mut b),
        Domain::Logistics => logistics(&mut b),
    }
    let key = b.rng.rangef(0.8, 1.2);
    let lights = lights(&mut b.rng, key);
    LayoutPlan { fixtures: b.fixtures, placements: b.placements, workspace: SCENE_WORKSPACE, lights }
}

/// Produce the supermarket's crate is filled with (those of the suite's pool).
const PRODUCE: &[&str] =
    &["apple", "orange", "lemon", "potato", "banana", "fruit", "bell_pepper", "mushroom"];

fn supermarket(b: &mut Builder<'_>, with_fridge: bool) {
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
    // Loose items first, so that every container a camera looks into is filled: a basket on the
    // floor, and in larger scenes a produce crate on a stand and a bargain bin.
    let (bx, by) = (b.rng.range(-0.5, 0.2), -0.65);
    b.open_box("basket", [bx, by], 0.0, [0.45, 0.32, 0.22], 0.01, [0.8, 0.1, 0.1]);
    let n_basket = 4 + b.rng.below(2);
    b.pile(n_basket, [bx - 0.21, by - 0.15], [bx + 0.21, by + 0.15], 0.012, &mut |b| {
        b.pick_category(&[Supermarket])
    });
    if b.max_objects >= 20 {
        let (cx, cy) = (-width / 2.0 - 0.45, -0.1);
        b.fixture("stand/top".into(), [cx, cy, 0.58], [0.6, 0.45, 0.04], [0.45, 0.32, 0.2]);
        b.fixture("stand/base".into(), [cx, cy, 0.28], [0.5, 0.35, 0.56], [0.45, 0.32, 0.2]);
        b.open_box("crate", [cx, cy], 0.6, [0.52, 0.38, 0.16], 0.015, [0.7, 0.55, 0.35]);
        let n_crate = 5 + b.rng.below(2);
        b.pile(n_crate, [cx - 0.245, cy - 0.175], [cx + 0.245, cy + 0.175], 0.615, &mut |b| {
            b.pick_named(PRODUCE, &[Supermarket])
        });
        let (gx, gy) = (width / 2.0 + 0.45, -1.0);
        b.open_box("bargain", [gx, gy], 0.0, [0.7, 0.5, 0.42], 0.015, [0.9, 0.75, 0.1]);
        let n_bargain = 6 + b.rng.below(3);
        b.pile(n_bargain, [gx - 0.335, gy - 0.235], [gx + 0.335, gy + 0.235], 0.015, &mut |b| {
            b.pick_category(&[Supermarket])
        });
    }
    if with_fridge {
        fridge(b, -width / 2.0 - 0.85, depth / 2.0 + 0.02);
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
    b.scatter_on(
        n_cap,
        [cap_x - 0.22, -0.32],
        [cap_x + 0.22, 0.12],
        0.515,
        &[Supermarket],
        &mut display_rest,
    );
    // Facings: one product per shelf segment, repeated side by side, one or two rows deep; some
    // missing, some fallen on their side, some tipped over backwards.
    let per_shelf = ((b.max_objects - b.placed().min(b.max_objects)) / n_shelves).max(2);
    for (i, &top) in tops.iter().enumerate() {
        let clearance = if i + 1 < tops.len() { tops[i + 1] - top - board - 0.01 } else { 0.5 };
        // A shelf's products start anywhere along it (what they need is about 8 cm each), with
        // sold-out gaps between facings.
        let need = (per_shelf as f64 * 0.08).min(width - 0.07);
        let mut x = -width / 2.0 + 0.02 + b.rng.range(0.0, width - 0.07 - need);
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
            let round = matches!(
                model.symmetry.group(),
                SymmetryGroup::Cone(_) | SymmetryGroup::Cylinder(_) | SymmetryGroup::Any
            );
            for _ in 0..facings {
                if x + ext[0] > width / 2.0 - 0.01 {
                    break;
                }
                for r in 0..rows {
                    let y = -depth / 2.0 + ext[1] / 2.0 + 0.01 + r as f64 * (ext[1] + 0.01);
                    if b.rng.chance(0.12) {
                        continue; // missing from the facing
                    }
                    let u = b.rng.unit();
                    if !round && u < 0.1 && ext[2] + 0.01 < depth && ext[1] < clearance {
                        // Tipped over backwards: lying with its top towards the back of the shelf.
                        // Only for products that do not roll (rapier has no rolling resistance).
                        let rot = Rotation3::from_axis_angle(&Vector3::x_axis(), -FRAC_PI_2) * upright(0.0);
                        let y = -depth / 2.0 + ext[2] / 2.0 + 0.01;
                        b.place(model.clone(), rot, [x + ext[0] / 2.0, y, top + ext[1] / 2.0 + 0.01]);
                    } else if u < 0.2 && ext[2] < depth - 0.02 && ext[0] < clearance {
                        // Fallen sideways in its slot: its axis along the shelf's depth (a round
                        // product rolls only against its neighbours).
                        let rot = upright(0.0) * Rotation3::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2);
                        let e = world_half_extent(&rot, model.size_m);
                        let y = -depth / 2.0 + e[1] + 0.01;
                        b.place(model.clone(), rot, [x + ext[0] / 2.0, y, top + e[2] + 0.005]);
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
            x += if b.rng.chance(0.3) { b.rng.range(0.08, 0.2) } else { 0.02 };
        }
    }
}

/// A reach-in cooler left of a supermarket's shelving unit (and its produce stand), its right side
/// at `right_x` and its back at `back_y`: white walls on a plinth, 2–3 shelves of standing products
/// (what the pool's supermarket categories give that fits under the shelf above), and a
/// `fridge_door` hinged on the right front edge, opened 60–80° (the close-door task's start) on a
/// revolute joint as the household cabinet's door is. Products go in before the shelving unit's
/// facings take the rest of the scene's objects.
fn fridge(b: &mut Builder<'_>, right_x: f64, back_y: f64) {
    use Domain::Supermarket;
    let door = b.part_model(PartKind::FridgeDoor);
    let [door_w, door_h, _] = door.size_m.map(f64::from);
    let (wall, depth, plinth, door_z0) = (0.02, 0.6, 0.1, 0.06);
    let height = door_z0 + door_h + 0.02;
    let (cx, cy) = (right_x - door_w / 2.0, back_y - depth / 2.0);
    let white = [b.rng.rangef(0.85, 0.95), b.rng.rangef(0.85, 0.95), b.rng.rangef(0.85, 0.95)];
    let body = b.fixture(
        "fridge/back".into(),
        [cx, back_y - wall / 2.0, height / 2.0],
        [door_w, wall, height],
        white,
    );
    for (k, s) in [-1.0, 1.0].into_iter().enumerate() {
        b.fixture(
            format!("fridge/side{k}"),
            [cx + s * (door_w - wall) / 2.0, cy, height / 2.0],
            [wall, depth, height],
            white,
        );
    }
    let inner_w = door_w - 2.0 * wall;
    let inner_d = depth - wall;
    let inner_cy = cy - wall / 2.0;
    b.fixture("fridge/plinth".into(), [cx, inner_cy, plinth / 2.0], [inner_w, inner_d, plinth], white);
    let ceiling = height - 0.04;
    b.fixture("fridge/top".into(), [cx, inner_cy, height - 0.02], [inner_w, inner_d, 0.04], white);
    // Shelves (wire racks as boards), 3 cm short of the front; the levels are the plinth and each.
    let n_shelves = 2 + b.rng.below(2);
    let board = 0.015;
    let grey = [0.6, 0.62, 0.65];
    let mut levels = vec![plinth];
    for k in 1..=n_shelves {
        let z = plinth + k as f64 * (ceiling - plinth) / (n_shelves + 1) as f64;
        b.fixture(
            format!("fridge/shelf{}", k - 1),
            [cx, inner_cy + 0.015, z - board / 2.0],
            [inner_w, inner_d - 0.03, board],
            grey,
        );
        levels.push(z);
    }
    // Stock: standing products side by side from the left, near the front, 2–3 per level.
    let front_y = back_y - depth;
    for (i, &z) in levels.iter().enumerate() {
        let above = levels.get(i + 1).map_or(ceiling, |&n| n - board);
        let clearance = above - z - 0.01;
        let mut x = cx - inner_w / 2.0 + 0.01 + b.rng.range(0.0, 0.05);
        let (want, mut placed) = (2 + b.rng.below(2), 0);
        while placed < want && !b.full() && x < cx + inner_w / 2.0 - 0.05 {
            let cat = b.pick_category(&[Supermarket]);
            let Some(model) = b.model(&cat) else { break };
            let ext = upright_extent(model.size_m);
            if ext[2] > clearance || ext[1] > inner_d - 0.06 || x + ext[0] > cx + inner_w / 2.0 - 0.01 {
                x += 0.03;
                continue;
            }
            let y = front_y + 0.04 + ext[1] / 2.0 + b.rng.range(0.0, 0.05);
            let yaw = b.rng.range(-0.15, 0.15);
            b.place(model, upright(yaw), [x + ext[0] / 2.0, y, z + ext[2] / 2.0 + 0.004]);
            placed += 1;
            x += ext[0] + b.rng.range(0.02, 0.06);
        }
    }
    // The door: hinged on the right front edge, its panel just in front of the cabinet.
    let ajar = b.rng.range(60f64, 80.0).to_radians();
    let hinge = Vector3::new(right_x, front_y - 0.012, door_z0 + door_h / 2.0);
    b.hang_door("fridge/door", door, hinge, ajar, body, white);
}

fn household(b: &mut Builder<'_>) {
    use Domain::{Household, Supermarket};
    let wood = [b.rng.rangef(0.4, 0.7), b.rng.rangef(0.3, 0.5), b.rng.rangef(0.2, 0.35)];
    let cab_color = [b.rng.rangef(0.7, 0.95), b.rng.rangef(0.7, 0.95), b.rng.rangef(0.7, 0.95)];
    let n_drawer = if b.max_objects >= 10 { 3 + b.rng.below(2) } else { 0 };
    let n_cabinet = if b.max_objects >= 20 { 4 + b.rng.below(2) } else { 0 };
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
    // Drawer: an open tray (its floor on the prismatic joint; back and sides attached to it) sliding
    // along −y, opened 5–20 cm, or 20–30 cm when things lie in it; it runs out to 48 cm. Its front
    // is a `drawer_front` (a panel with a bar handle), an evaluated object on the drawer's body.
    let open = if n_drawer > 0 { b.rng.range(0.2, 0.3) } else { b.rng.range(0.05, 0.2) };
    let front = b.part_model(PartKind::DrawerFront);
    let [fw, fh, fd] = front.size_m.map(f64::from);
    let (dl, dd, wall) = (fw, cd - 0.06, 0.012);
    let inner_h = (fh - 0.03).min(0.13);
    let (dx, dy, dz0) = (-cw / 4.0, cy - open + 0.01, ch * 0.55 + 0.01);
    let floor_center = [dx, dy, dz0 + wall / 2.0];
    let drawer = b.fixture("cabinet/drawer".into(), floor_center, [dl, dd, wall], wood);
    b.fixtures[drawer].joint = Some(JointInput {
        prismatic: true,
        parent: body,
        axis_world: -Vector3::y(),
        anchor_world_m: Vector3::from(floor_center),
        limits: [-open, DRAWER_TRAVEL_M - open],
    });
    let parts = [
        ("back", [dx, dy + dd / 2.0 - wall / 2.0, dz0 + inner_h / 2.0], [dl, wall, inner_h]),
        (
            "side0",
            [dx - dl / 2.0 + wall / 2.0, dy - wall / 2.0, dz0 + inner_h / 2.0],
            [wall, dd - wall, inner_h],
        ),
        (
            "side1",
            [dx + dl / 2.0 - wall / 2.0, dy - wall / 2.0, dz0 + inner_h / 2.0],
            [wall, dd - wall, inner_h],
        ),
    ];
    for (name, c, size) in parts {
        let k = b.fixture(format!("cabinet/drawer/{name}"), c, size, wood);
        b.fixtures[k].attached_to = Some(drawer);
    }
    // The front's panel stands on the tray's front edge, its back face there (object −z is world +y).
    let front_center = [dx, dy - dd / 2.0 - fd / 2.0, dz0 + fh / 2.0];
    b.attach(front, upright(0.0), front_center, drawer);
    // Door: a `cabinet_door` (a panel with a bar handle by its free edge) hinged on the cabinet's
    // right outer edge, ajar by 10–60°, or opened 60–80° when things stand in the bay behind it (the
    // table stands clear of its swing).
    let ajar = if n_cabinet > 0 { b.rng.range(60f64, 80.0) } else { b.rng.range(10f64, 60.0) }.to_radians();
    let door = b.part_model(PartKind::CabinetDoor);
    let door_h = f64::from(door.size_m[1]);
    let hinge = Vector3::new(cw / 2.0, cy - cd / 2.0 - 0.012, 0.08 + door_h / 2.0);
    b.hang_door("cabinet/door", door, hinge, ajar, body, wood);
    // Things put away: in the open part of the drawer (cutlery, tools, small items, any way they
    // fell), and on the floor of the bay behind the door.
    if n_drawer > 0 {
        let front_y = dy - dd / 2.0 + wall;
        let lo = [dx - dl / 2.0 + wall, front_y];
        let hi = [dx + dl / 2.0 - wall, front_y + open - 0.03];
        let small = |b: &mut Builder<'_>| {
            let tools = [
                "fork",
                "knife",
                "spoon",
                "spatula",
                "whisk",
                "ladle",
                "screwdriver",
                "pliers",
                "scissors",
                "marker",
                "pen",
                "wrench",
                "hammer",
                "phone",
                "remote",
                "sponge",
                "key",
            ];
            b.pick_named(&tools, &[Household])
        };
        let mut pick = small;
        b.pile(n_drawer, lo, hi, dz0 + wall, &mut pick);
    }
    if n_cabinet > 0 {
        let lo = [0.03, cy - cd / 2.0 + 0.04];
        let hi = [cw / 2.0 - 0.04, cy + cd / 2.0 - 0.04];
        b.scatter_on(n_cabinet, lo, hi, 0.07, &[Household, Supermarket], &mut household_rest);
    }
    // Dining table in front.
    let (tx, ty, tl, tw, th) =
        (b.rng.range(-0.3, 0.3), -0.5, b.rng.range(0.9, 1.3), b.rng.range(0.6, 0.8), 0.75);
    b.fixture("table/top".into(), [tx, ty, th - 0.02], [tl, tw, 0.04], wood);
    for (k, (sx, sy)) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)].into_iter().enumerate() {
        b.fixture(
            format!("table/leg{k}"),
            [tx + sx * (tl / 2.0 - 0.04), ty + sy * (tw / 2.0 - 0.04), (th - 0.04) / 2.0],
            [0.05, 0.05, th - 0.04],
            wood,
        );
    }
    let rest_budget = b.max_objects.saturating_sub(b.placed());
    let n_table = rest_budget * 3 / 5;
    let n_counter = rest_budget - n_table;
    b.scatter_on(
        n_table,
        [tx - tl / 2.0 + 0.05, ty - tw / 2.0 + 0.05],
        [tx + tl / 2.0 - 0.05, ty + tw / 2.0 - 0.05],
        th,
        &[Household, Supermarket],
        &mut household_rest,
    );
    b.scatter_on(
        n_counter,
        [-cw / 2.0 + 0.04, cy - cd / 2.0 + 0.04],
        [cw / 2.0 - 0.04, cy + cd / 2.0 - 0.06],
        ch + 0.04,
        &[Household, Supermarket],
        &mut household_rest,
    );
}

fn logistics(b: &mut Builder<'_>) {
    use Domain::{Logistics, Supermarket};
    let wood = [0.72, 0.58, 0.4];
    // A tote with mixed items and a bin-picking pile in a larger bin, both filled by random drops.
    let (tx, ty) = (0.5, 0.5);
    b.open_box("tote", [tx, ty], 0.0, [0.6, 0.4, 0.25], 0.012, [0.1, 0.3, 0.7]);
    let n_tote = (5 + b.rng.below(3)).min(b.max_objects / 3).max(3);
    b.pile(n_tote, [tx - 0.288, ty - 0.188], [tx + 0.288, ty + 0.188], 0.012, &mut |b| {
        b.pick_category(&[Logistics, Supermarket])
    });
    let (bx, by) = (0.5, -0.4);
    b.open_box("bin", [bx, by], 0.0, [0.7, 0.5, 0.2], 0.012, [0.3, 0.3, 0.32]);
    let n_pile = (6 + b.rng.below(5)).min(b.max_objects * 2 / 5).max(3);
    b.pile(n_pile, [bx - 0.338, by - 0.238], [bx + 0.338, by + 0.238], 0.012, &mut |b| {
        b.pick_category(&[Logistics, Supermarket])
    });
    // A conveyor segment: belt on legs with side rails, parcels and items on it, any face down.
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
    let n_conv = (5 + b.rng.below(3)).min(b.max_objects / 4).max(3);
    b.scatter_on(n_conv, [cx - 0.75, cy - 0.2], [cx + 0.75, cy + 0.2], cz, &[Logistics], &mut conveyor_rest);
    // Pallet (EUR size) with stacked shipping boxes in a grid, 1–3 layers, lying on their largest
    // face; a few parcels thrown on top at any orientation.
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
    let n_top = 2 + b.rng.below(2);
    let mut z = 0.145;
    let mut stack = [0.0, 0.0];
    'layers: for _ in 0..layers {
        let Some(model) = b.model(&box_cat) else { break };
        let ext = [f64::from(model.size_m[0]), f64::from(model.size_m[2]), f64::from(model.size_m[1])];
        let nx = ((1.15 / (ext[0] + 0.01)).floor() as usize).clamp(1, 4);
        let ny = ((0.75 / (ext[1] + 0.01)).floor() as usize).clamp(1, 3);
        stack = [nx as f64 * (ext[0] + 0.01) / 2.0, ny as f64 * (ext[1] + 0.01) / 2.0];
        for i in 0..nx {
            for j in 0..ny {
                if b.placed() + n_top >= b.max_objects {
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
    let (lo, hi) = ([px - stack[0], py - stack[1]], [px + stack[0], py + stack[1]]);
    b.scatter_on(n_top, lo, hi, z, &[Logistics], &mut |_, _| Rest::Dropped);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_temperature_runs_from_warm_to_neutral_and_lights_vary_by_seed() {
        let warm = kelvin_rgb(3000.0);
        let day = kelvin_rgb(6500.0);
        assert!(warm[0] > warm[1] && warm[1] > warm[2], "{warm:?}");
        assert!(day.iter().all(|c| (c - 1.0).abs() < 0.08), "{day:?}");
        let a = lights(&mut Rng::new(1), 1.0);
        let b = lights(&mut Rng::new(2), 1.0);
        assert_eq!(a.len(), 3);
        assert_ne!(a[0].direction_world, b[0].direction_world);
        assert_ne!(a[2].intensity_rgb, b[2].intensity_rgb);
        for l in &a[..2] {
            assert!((l.direction_world.norm() - 1.0).abs() < 1e-9 && l.direction_world.z < 0.0);
        }
    }
}

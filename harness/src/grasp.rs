//! Grasp planning from the **predicted** pose and box plus the observed point cloud — never from
//! ground truth — and the per-object grasp trials of a run.
//!
//! Candidates ([`plan`]):
//! - **top-down** (approach along −z of the world) closing across each of the predicted box's two
//!   horizontal axes, the TCP as deep as the palm allows (palm 5 mm above the box top, or above
//!   the observed object top plus 5 mm where that is lower: [`observed_top_z`]) but with the
//!   fingertips at least 1 cm above the box bottom and 5 mm above the support the observed points
//!   show around the object ([`observed_support_z`]; a tilted object's box reaches below the table
//!   it lies on and above its highest point) — or only those 5 mm where the box's bottom lies within
//!   [`STANDS_ON_M`] of that support (a flat object lying on a table); and each of these again
//!   **shallow**, the pads only half the fingers' depth down the object
//!   ([`SHALLOW_OVERLAP_FRACTION`]), for objects between lower neighbours;
//! - **side** (approach horizontally along ±each horizontal axis, closing across the other), the TCP
//!   at the box centre's height or higher, so that the palm clears the same floor — for tall
//!   objects and shelves.
//!
//! - **pinch** ([`plan_pinch`]), only for a flat object that neither hand takes otherwise (a
//!   domino, a box cutter, pliers lying on a table): top-down as above with the fingertips 2 mm
//!   above the support the observed points show, at least 4 mm of pad on the object, where the
//!   view shows the object across at least half the box's width between the pads; where no such
//!   pinch exists, **slid** along the pads' axis and closing on the section the view shows there
//!   (its widest observed point from the box's plane, a side the pads lie flat against, at least
//!   6 mm of it between them): a box cutter whose middle the view shows hollow, pliers by a jaw.
//!
//! A candidate is rejected when the box is wider across the closing axis than the opening allows
//! (5 mm clearance each side), when the pads would overlap the object by less than 1 cm (too flat),
//! or when the open fingers (pre-shaped to the width plus 1 cm each side,
//! `GripperSpec::preshape_m`) or the palm, swept from the pre-grasp to the grasp, would contain more
//! than [`COLLISION_POINTS`] observed points (3 mm margin). The rest are ranked by
//! `score = base + 0.4·(1 − width / max_opening) + 0.2·min(1, overlap / finger_depth)`, with
//! base 1.0 for top-down and 0.6 for side grasps: prefer grasps from above, with room in the hand and
//! a deep hold. The best candidate is the one executed. The wide gripper is planned the same way
//! with its own geometry.
//!
//! Suction candidates ([`plan_suction`]): the cup on the centre of each face of the predicted box
//! whose outward normal is within 30° of up (approach along the normal, `SuctionTop`), within 60°
//! of up for a cup with `side_faces` (the flat cup and the pad on a carton leaning in a bin, also
//! along the normal: [`CUP_LEANING_FACE_DEG`]) or within 20° of horizontal (`SuctionSide`, for
//! shelves and stacked cartons; only for a cup with `side_faces`), and, where no face is within 30°
//! of up (a round fruit, a can lying on its side whose box
//! is turned about its axis), straight down onto the box's top over its centre. A placement is
//! rejected when the box is narrower there than the cup's diameter plus 5 mm each side, or when the
//! tool, swept from the pre-grasp to the face (a cylinder of the tool's radius plus 3 mm, from 1.5
//! cm in front of the face back), would contain more than [`COLLISION_POINTS`] observed points, or
//! when the observed points under the lip say it would not seal (not seen, not closed within the
//! cup's `seal_flatness_m` plus [`OBSERVED_LIP_ROOM_M`], tilted, a hole or an opening, a surface
//! rising into the cup); the cup then goes to the observed surface. Ranked by
//! `score = base + 0.2·min(1, width / 4r) + 0.2·cos(tilt)`, base 1.0 for placements from above and
//! 0.6 for side faces. The three cups — the flat 40 mm cup, the soft bellows cup
//! (`SuctionSpec::bellows`: its lip closes over a surface 4 mm out of plane, from above only) and
//! the 80 mm vacuum pad (`SuctionSpec::pad`: faces at least 9 cm wide) — are planned the same way
//! with their own geometry.
//!
//! **`auto`** ([`plan_choice`]): per object, the first of franka, wide, pinch (each hand in turn),
//! pad, bellows, suction whose planner finds a feasible grasp from the prediction — the small hand
//! first (it fits between neighbours and squeezes hardest per gram of hand), the wide one for what
//! the small one cannot span, a pinch for what lies too flat for either (before a cup: the cups'
//! seal test reads a flat tool's holes, a table 1 cm below, as its surface), the pad for the wide
//! flat faces of what no jaw spans (cartons: the most hold), the
//! bellows cup from above for the rest (it seals on the flat tops the flat cup seals on and on the
//! curved ones it does not), the flat cup for the sideways faces left. A pick that is then placed
//! upright (the grasp trials: [`plan_choice_placing`]) first takes the first jaw with a grasp that
//! [`can_place`] — not closing along the object's believed up direction, which would leave a
//! finger under it once turned upright (a can lying on its side held by its ends) — and within a
//! kind ranks those first; a cup is not chosen over a jaw only to place.
//!
//! Every planned grasp carries the planner's belief (`tcp_from_object`, `object_size_m`: the
//! predicted box in the TCP frame), from which the place stage turns the object upright.
//!
//! **Which objects count** ([`ungraspable_choice`], an evaluation-side label from the true box and
//! the view's true depth): an object counts when one of the run's kinds has a grasp that the
//! planner itself would make from the true box — the jaws' candidates as above; a cup placement
//! that is free of observed points, seals on the true surface (`GraspWorld::seals`) **and** whose
//! surface the view shows well enough for the planner's seal test. A seal no view can confirm
//! (a parcel's top hidden from a conveyor camera, a bread slice's top at grazing incidence) is no
//! grasp any pose estimate could lead to: such an object is listed as ungraspable ("its seal is
//! not seen"), not counted as a failed trial. So, from oracle poses and perfect depth, every counted
//! object has a plan.

use nalgebra::{Rotation3, Vector3};
use posebench_core::{
    Approach, Grasp, GripperChoice, GripperKind, GripperSet, GripperSpec, ObjectInstance, Pose, SuctionSpec,
};
use posebench_scenes::grasp::Tool;

/// Clearance between a pad and the box on each side, m.
pub const WIDTH_CLEARANCE_M: f64 = 0.003;
/// Narrowest width worth closing on: 1.5 × the 10 % opening below which a grasp counts as failed.
pub const MIN_WIDTH_FRACTION: f64 = 0.15;
/// Rotations of the top-down closing axis about the vertical tried besides the box axes, rad
/// (round objects have no preferred axis, and a turned hand may fit between neighbours).
pub const TOP_DOWN_YAWS_RAD: [f64; 3] = [0.0, std::f64::consts::FRAC_PI_6, -std::f64::consts::FRAC_PI_6];
/// Observed points tolerated inside the swept hand (depth noise), before a candidate is rejected.
pub const COLLISION_POINTS: usize = 2;
/// Margin around the hand's volumes in the collision test, m.
pub const COLLISION_MARGIN_M: f64 = 0.003;
/// Shortest pad overlap with the object, m.
pub const MIN_OVERLAP_M: f64 = 0.01;

/// What [`plan`] found: feasible grasps (best first) and why the others were rejected.
#[derive(Clone, Debug, Default)]
pub struct Plan {
    /// Feasible candidates, best first.
    pub grasps: Vec<Grasp>,
    /// One line per rejected candidate.
    pub rejected: Vec<String>,
}

/// Half the extent of a box (axes = columns of `r`, full sizes `size`) along the unit direction `u`.
fn half_extent(r: &Rotation3<f64>, size: &Vector3<f64>, u: &Vector3<f64>) -> f64 {
    (0..3).map(|k| (r.matrix().column(k).dot(u)).abs() * size[k] / 2.0).sum()
}

/// The box's horizontal axes: the two of its axes least aligned with world z, projected on the
/// horizontal plane.
fn horizontal_axes(r: &Rotation3<f64>) -> [Vector3<f64>; 2] {
    let m = r.matrix();
    let up = (0..3).max_by(|&a, &b| m[(2, a)].abs().total_cmp(&m[(2, b)].abs())).unwrap_or(1);
    let mut out = [Vector3::x(), Vector3::y()];
    let mut n = 0;
    for k in 0..3 {
        if k == up {
            continue;
        }
        let v = Vector3::new(m[(0, k)], m[(1, k)], 0.0);
        out[n] = if v.norm() > 1e-6 {
            v.normalize()
        } else if n == 0 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        n += 1;
    }
    // Make the second exactly perpendicular to the first in the horizontal plane.
    let second = Vector3::z().cross(&out[0]);
    out[1] = if second.dot(&out[1]) >= 0.0 { second } else { -second };
    out
}

/// A TCP frame from its closing (`y`) and approach (`z`) axes.
fn tcp_frame(closing: Vector3<f64>, approach: Vector3<f64>, origin: Vector3<f64>) -> Pose {
    let x = closing.cross(&approach);
    let m = nalgebra::Matrix3::from_columns(&[x, closing, approach]);
    Pose::new(Rotation3::from_matrix_unchecked(m), origin)
}

/// Observed points inside the hand (open, swept from the pre-grasp to the grasp).
fn points_in_hand(
    tcp: &Pose,
    cloud: &[Vector3<f64>],
    g: &GripperSpec,
    pre_grasp_m: f64,
    width_m: f64,
) -> usize {
    let inv = tcp.inverse();
    let m = COLLISION_MARGIN_M;
    let (d, o, t, w) = (g.finger_depth_m, g.preshape_m(width_m), g.finger_thickness_m, g.finger_width_m);
    let [px, py, pz] = g.palm_size_m;
    let inside =
        |p: &Vector3<f64>, lo: [f64; 3], hi: [f64; 3]| (0..3).all(|k| p[k] >= lo[k] - m && p[k] <= hi[k] + m);
    cloud
        .iter()
        .filter(|p| {
            let q = inv.transform_point(&(**p).into()).coords;
            let z_back = -d / 2.0 - pre_grasp_m;
            inside(&q, [-w / 2.0, o / 2.0, z_back], [w / 2.0, o / 2.0 + t, d / 2.0])
                || inside(&q, [-w / 2.0, -o / 2.0 - t, z_back], [w / 2.0, -o / 2.0, d / 2.0])
                || inside(&q, [-px / 2.0, -py / 2.0, z_back - pz], [px / 2.0, py / 2.0, -d / 2.0])
        })
        .count()
}

/// The observed points within `reach` of `centre` (the only ones a tool near it can meet).
fn near_points(cloud: &[Vector3<f64>], centre: &Vector3<f64>, reach: f64) -> Vec<Vector3<f64>> {
    cloud.iter().filter(|p| (*p - centre).norm() <= reach).copied().collect()
}

/// The observed points the hand `g`, planned on a box of full sides `size_m` centred at `centre`
/// from `pre_grasp_m` back, can meet.
fn near_hand(
    cloud: &[Vector3<f64>],
    centre: &Vector3<f64>,
    size_m: &Vector3<f64>,
    g: &GripperSpec,
    pre_grasp_m: f64,
) -> Vec<Vector3<f64>> {
    near_points(cloud, centre, size_m.norm() / 2.0 + g.palm_size_m[1] + pre_grasp_m + 0.05)
}

/// The observed points the cup `s`, placed on a box of full sides `size_m` centred at `centre`
/// from `pre_grasp_m` back, can meet.
fn near_tool(
    cloud: &[Vector3<f64>],
    centre: &Vector3<f64>,
    size_m: &Vector3<f64>,
    s: &SuctionSpec,
    pre_grasp_m: f64,
) -> Vec<Vector3<f64>> {
    near_points(cloud, centre, size_m.norm() / 2.0 + pre_grasp_m + s.tool_length_m + 0.05)
}

/// The top-down closing axes tried on a box of rotation `r`: each of its horizontal axes, turned
/// by each of [`TOP_DOWN_YAWS_RAD`], named ("across axis a turned 30°").
fn top_down_closings(r: &Rotation3<f64>) -> Vec<(String, Vector3<f64>)> {
    let axes = horizontal_axes(r);
    let mut out = Vec::new();
    for (k, axis) in axes.iter().enumerate() {
        for yaw in TOP_DOWN_YAWS_RAD {
            let closing = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw) * axis;
            out.push((format!("across axis {} turned {:.0}°", ["a", "b"][k], yaw.to_degrees()), closing));
        }
    }
    out
}

/// Why the hand `g` cannot close across `width_m` of a box (candidate `name`): wider than its
/// opening less the clearances, or thinner than is worth closing on.
fn width_refused(name: &str, width_m: f64, g: &GripperSpec) -> Option<String> {
    if width_m + 2.0 * WIDTH_CLEARANCE_M > g.max_opening_m {
        return Some(format!(
            "{name}: box {:.1} cm wide, the hand opens {:.1} cm",
            width_m * 100.0,
            g.max_opening_m * 100.0
        ));
    }
    (width_m < MIN_WIDTH_FRACTION * g.max_opening_m)
        .then(|| format!("{name}: box {:.1} mm thin, below the 10 % success opening", width_m * 1e3))
}

/// A planned grasp of `gripper` at `tcp`, carrying the belief it was planned from (the box at
/// `world_from_object`, full sides `size_m`).
fn planned(
    tcp: Pose,
    approach: Approach,
    width_m: f64,
    score: f64,
    gripper: GripperKind,
    world_from_object: &Pose,
    size_m: &Vector3<f64>,
) -> Grasp {
    Grasp {
        world_from_tcp: tcp,
        approach,
        width_m,
        score,
        gripper,
        tcp_from_object: Some(tcp.inverse().compose(world_from_object)),
        object_size_m: Some(*size_m),
    }
}

/// Ring around a box's footprint in which [`observed_support_z`] looks for the support, m: from
/// this far outside the footprint ...
pub const SUPPORT_RING_INNER_M: f64 = 0.005;
/// ... to this far.
pub const SUPPORT_RING_OUTER_M: f64 = 0.04;
/// Clearance of the fingertips (and a side grasp's palm) above the observed support, m.
pub const SUPPORT_CLEARANCE_M: f64 = 0.005;
/// Thickness of the height layers [`observed_support_z`] counts points in, m.
pub const SUPPORT_LAYER_M: f64 = 0.005;
/// A box whose bottom lies within this of the observed support stands on it, m ([`plan`]'s floor).
pub const STANDS_ON_M: f64 = 0.01;
/// How deep a shallow top-down grasp holds the object, as a fraction of the finger depth.
pub const SHALLOW_OVERLAP_FRACTION: f64 = 0.5;

/// The height of the surface a box at `c` (rotation `r`, full sides `size_m`) rests on, as the
/// observed points say: of the points in a ring [`SUPPORT_RING_INNER_M`]–[`SUPPORT_RING_OUTER_M`]
/// outside its footprint (the rectangle of its two horizontal axes) and below its centre, binned in
/// [`SUPPORT_LAYER_M`] layers, the lowest layer holding at least 15 % of them (and 10 points) — a
/// table or shelf board seen around the object is one dense layer, a neighbour's side spreads over
/// many — and its median. `None` when no layer is dense enough. Erring low is harmless (the box's
/// own bottom then bounds the fingers); a tilted object's box reaches below the surface it lies on,
/// and fingertips planned by that box alone would be driven into the table.
pub fn observed_support_z(
    r: &Rotation3<f64>,
    size_m: &Vector3<f64>,
    c: &Vector3<f64>,
    cloud: &[Vector3<f64>],
) -> Option<f64> {
    let [a, b] = horizontal_axes(r);
    let (ea, eb) = (half_extent(r, size_m, &a), half_extent(r, size_m, &b));
    let bottom = c.z - half_extent(r, size_m, &Vector3::z());
    let lo = bottom - 0.05;
    let zs: Vec<f64> = cloud
        .iter()
        .filter(|p| {
            let d = *p - c;
            let (u, v) = (d.dot(&a).abs(), d.dot(&b).abs());
            let outer = u <= ea + SUPPORT_RING_OUTER_M && v <= eb + SUPPORT_RING_OUTER_M;
            let inner = u < ea + SUPPORT_RING_INNER_M && v < eb + SUPPORT_RING_INNER_M;
            outer && !inner && p.z < c.z && p.z >= lo
        })
        .map(|p| p.z)
        .collect();
    let n_bins = ((c.z - lo) / SUPPORT_LAYER_M).ceil().max(1.0) as usize;
    let mut bins = vec![Vec::new(); n_bins];
    for z in &zs {
        bins[(((z - lo) / SUPPORT_LAYER_M) as usize).min(n_bins - 1)].push(*z);
    }
    let need = (zs.len() as f64 * 0.15).max(10.0);
    let mut layer = bins.into_iter().find(|b| b.len() as f64 >= need)?;
    layer.sort_by(f64::total_cmp);
    Some(layer[layer.len() / 2])
}

/// The height of the object's top as the observed points inside its box (3 mm margin) and above
/// `above_z` (the support: a tilted box reaches under the table, whose points are no top) say:
/// their 98th percentile, `None` with fewer than 10 of them. A tilted box's top corner rises above
/// the object it bounds, and a palm kept above that corner holds the object by its top alone.
pub fn observed_top_z(
    world_from_object: &Pose,
    size_m: &Vector3<f64>,
    cloud: &[Vector3<f64>],
    above_z: f64,
) -> Option<f64> {
    let inv = world_from_object.inverse();
    let mut zs: Vec<f64> = cloud
        .iter()
        .filter(|p| {
            let q = inv.transform_point(&(**p).into()).coords;
            p.z > above_z && (0..3).all(|k| q[k].abs() <= size_m[k] / 2.0 + COLLISION_MARGIN_M)
        })
        .map(|p| p.z)
        .collect();
    if zs.len() < 10 {
        return None;
    }
    zs.sort_by(f64::total_cmp);
    Some(zs[((zs.len() as f64 * 0.98) as usize).min(zs.len() - 1)])
}

/// What the observed points say around a box, for a hand planned on it.
struct Observed {
    /// The points the hand can meet ([`near_hand`]).
    near: Vec<Vector3<f64>>,
    /// Half the box's vertical extent, m.
    hz: f64,
    /// The support it rests on ([`observed_support_z`]).
    support: Option<f64>,
    /// The top the hand works to: the box's, or lower, 5 mm above the observed object's
    /// ([`observed_top_z`], above the support; the margin keeps the hand where the box put it
    /// unless the box's top clearly overshoots the object).
    top: f64,
}

impl Observed {
    fn of(
        world_from_object: &Pose,
        size_m: &Vector3<f64>,
        cloud_world: &[Vector3<f64>],
        g: &GripperSpec,
        pre_grasp_m: f64,
    ) -> Observed {
        let (r, c) = (&world_from_object.rotation, world_from_object.translation_m);
        let near = near_hand(cloud_world, &c, size_m, g, pre_grasp_m);
        let hz = half_extent(r, size_m, &Vector3::z());
        let support = observed_support_z(r, size_m, &c, &near);
        let above = support.map_or(f64::NEG_INFINITY, |s| s + SUPPORT_LAYER_M);
        let top = observed_top_z(world_from_object, size_m, &near, above)
            .map_or(c.z + hz, |t| (t + 0.005).min(c.z + hz));
        Observed { near, hz, support, top }
    }
}

/// Plans grasps of a box at `world_from_object` with full sides `size_m` (both predicted), against the
/// observed points `cloud_world` (any points; those far from the box are ignored).
pub fn plan(
    world_from_object: &Pose,
    size_m: &Vector3<f64>,
    cloud_world: &[Vector3<f64>],
    g: &GripperSpec,
    pre_grasp_m: f64,
) -> Plan {
    let r = &world_from_object.rotation;
    let c = world_from_object.translation_m;
    let Observed { near, hz, support, top } =
        Observed::of(world_from_object, size_m, cloud_world, g, pre_grasp_m);
    // The hand's floor: 1 cm above the box's bottom or, higher, 5 mm above the observed support it
    // rests on (a tilted object's box reaches below it); the object starts at the higher of the two.
    // A box that stands on the observed support (its bottom within `STANDS_ON_M` of it) lets the
    // tips down to the support's clearance: a marker lying on a table is held by its lower half too.
    let box_bottom = c.z - hz;
    let floor = support.map_or(box_bottom + 0.01, |s| {
        if (s - box_bottom).abs() <= STANDS_ON_M {
            s + SUPPORT_CLEARANCE_M
        } else {
            (box_bottom + 0.01).max(s + SUPPORT_CLEARANCE_M)
        }
    });
    let bottom = support.map_or(box_bottom, |s| s.max(box_bottom)).min(top);
    let d = g.finger_depth_m;
    let [axis_a, axis_b] = horizontal_axes(r);
    let mut out = Plan::default();
    let mut consider = |name: String,
                        approach: Approach,
                        closing: Vector3<f64>,
                        dir: Vector3<f64>,
                        origin: Vector3<f64>,
                        overlap: f64| {
        let width = 2.0 * half_extent(r, size_m, &closing);
        if let Some(why) = width_refused(&name, width, g) {
            out.rejected.push(why);
            return;
        }
        if overlap < MIN_OVERLAP_M {
            out.rejected
                .push(format!("{name}: pads would overlap the object by {:.1} mm (too flat)", overlap * 1e3));
            return;
        }
        let tcp = tcp_frame(closing, dir, origin);
        let hits = points_in_hand(&tcp, &near, g, pre_grasp_m, width);
        if hits > COLLISION_POINTS {
            out.rejected.push(format!("{name}: the hand would collide with {hits} observed points"));
            return;
        }
        let base = if approach == Approach::TopDown { 1.0 } else { 0.6 };
        let score = base + 0.4 * (1.0 - width / g.max_opening_m) + 0.2 * (overlap / d).min(1.0);
        out.grasps.push(planned(tcp, approach, width, score, GripperKind::Franka, world_from_object, size_m));
    };
    // Top-down: the TCP as low as the palm (5 mm above the top) and the tips (at the floor) allow;
    // and, where that holds the object deeper than `SHALLOW_OVERLAP_FRACTION` of the fingers, the
    // same grasps with the tips only that deep (between neighbours lower than the object, the deep
    // fingers meet them; the shallow ones rank after the deep ones by their overlap).
    let tcp_z = (top - d / 2.0 + 0.005).max(floor + d / 2.0);
    let overlap = top - (tcp_z - d / 2.0).max(bottom);
    let shallow = (SHALLOW_OVERLAP_FRACTION * d).max(MIN_OVERLAP_M + 0.005);
    let mut depths = vec![("", tcp_z, overlap.min(d))];
    if overlap.min(d) > shallow + 0.005 {
        depths.push((" shallow", top - shallow + d / 2.0, shallow));
    }
    let closings = top_down_closings(r);
    for (tag, tcp_z, overlap) in depths {
        for (which, closing) in &closings {
            consider(
                format!("top-down{tag} {which}"),
                Approach::TopDown,
                *closing,
                -Vector3::z(),
                Vector3::new(c.x, c.y, tcp_z),
                overlap,
            );
        }
    }
    // Side: horizontal approach; palm (half-height px/2 along TCP x = vertical) at the floor.
    let side_z = c.z.max(floor + g.palm_size_m[0] / 2.0);
    let side_overlap =
        (top.min(side_z + g.finger_width_m / 2.0) - (side_z - g.finger_width_m / 2.0)).max(0.0);
    for (k, (dir, closing)) in
        [(axis_a, axis_b), (-axis_a, axis_b), (axis_b, axis_a), (-axis_b, axis_a)].into_iter().enumerate()
    {
        let e = half_extent(r, size_m, &dir);
        // Pads centred on the box when it is shallow enough; otherwise palm 5 mm from the near face.
        let s = (-e + d / 2.0 - 0.005).min(0.0);
        let origin = Vector3::new(c.x, c.y, side_z) + dir * s;
        let depth_overlap = (e + s + d / 2.0).min(d).min(2.0 * e);
        consider(
            format!("side {}", ["+a", "-a", "+b", "-b"][k]),
            Approach::Side,
            closing,
            dir,
            origin,
            side_overlap.min(depth_overlap),
        );
    }
    out.grasps.sort_by(|x, y| y.score.total_cmp(&x.score));
    out
}

/// Fingertips' clearance above the observed support in a pinch ([`plan_pinch`]), m.
pub const PINCH_CLEARANCE_M: f64 = 0.002;
/// Shortest pad overlap of a pinch, m.
pub const PINCH_MIN_OVERLAP_M: f64 = 0.004;
/// How much of the box's width across the closing axis a pinch needs the view to show filled by
/// the object between the pads: a flat solid (a domino, a phone) fills it, pliers' jaws and
/// handles more than half of it (0.53–1.0 on grasp-validation-60); scissors, whose box is set by
/// their rings, show converging shanks there (0–0.11), which a squeeze drives out along their
/// length.
pub const PINCH_FILL: f64 = 0.5;

/// Pinches for a flat object lying on a support that [`plan`]'s fingertips, kept
/// [`SUPPORT_CLEARANCE_M`] above the support with [`MIN_OVERLAP_M`] of pad, cannot take (a domino,
/// scissors, a box cutter): top-down across each horizontal axis of the predicted box (and turned
/// by [`TOP_DOWN_YAWS_RAD`]), the fingertips [`PINCH_CLEARANCE_M`] above the support, at least
/// [`PINCH_MIN_OVERLAP_M`] of pad on the object. Only for a box whose bottom lies within
/// [`STANDS_ON_M`] of the observed support, and where the view shows the object across
/// [`PINCH_FILL`] of the box's width between the pads; the collision test leaves out the points
/// below the fingertips (the support, which they never go below). Ranked
/// `0.2 + 0.4·(1 − width / max_opening)`; where none is kept, the slid pinches
/// (`PinchSite::sections`) instead. Tried after both hands' own grasps and before the cups
/// ([`plan_choice_where`]).
pub fn plan_pinch(
    world_from_object: &Pose,
    size_m: &Vector3<f64>,
    cloud_world: &[Vector3<f64>],
    g: &GripperSpec,
    pre_grasp_m: f64,
) -> Plan {
    let r = &world_from_object.rotation;
    let c = world_from_object.translation_m;
    let Observed { near, hz, support, top } =
        Observed::of(world_from_object, size_m, cloud_world, g, pre_grasp_m);
    let mut out = Plan::default();
    let Some(support) = support else {
        out.rejected.push("pinch: no support seen under it".into());
        return out;
    };
    if (support - (c.z - hz)).abs() > STANDS_ON_M {
        out.rejected.push(format!(
            "pinch: it does not lie on the support seen ({:.1} cm from it)",
            (support - (c.z - hz)).abs() * 100.0
        ));
        return out;
    }
    let tips = support + PINCH_CLEARANCE_M;
    let overlap = (top - tips).min(g.finger_depth_m);
    if overlap < PINCH_MIN_OVERLAP_M {
        out.rejected.push(format!("pinch: {:.1} mm of pad on it, too flat", overlap * 1e3));
        return out;
    }
    let above: Vec<Vector3<f64>> = near.into_iter().filter(|p| p.z >= tips).collect();
    for (which, closing) in top_down_closings(r) {
        let name = format!("pinch {which}");
        let width = 2.0 * half_extent(r, size_m, &closing);
        if let Some(why) = width_refused(&name, width, g) {
            out.rejected.push(why);
            continue;
        }
        let tcp = tcp_frame(closing, -Vector3::z(), Vector3::new(c.x, c.y, tips + g.finger_depth_m / 2.0));
        let hits = points_in_hand(&tcp, &above, g, pre_grasp_m, width);
        if hits > COLLISION_POINTS {
            out.rejected.push(format!("{name}: the hand would collide with {hits} observed points"));
            continue;
        }
        // What the view shows between the pads, across the closing axis.
        let inv = tcp.inverse();
        let (lo, hi) = above
            .iter()
            .map(|p| inv.transform_point(&(*p).into()).coords)
            .filter(|q| {
                q.x.abs() <= g.finger_width_m / 2.0
                    && q.y.abs() <= width / 2.0 + 0.002
                    && q.z <= g.finger_depth_m / 2.0 - 0.001
                    && q.z >= g.finger_depth_m / 2.0 - overlap - 0.003
            })
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| (lo.min(q.y), hi.max(q.y)));
        let filled = (hi - lo).max(0.0);
        if filled < PINCH_FILL * width {
            out.rejected.push(format!(
                "{name}: the view shows it {:.1} of the box's {:.1} cm between the pads",
                filled * 100.0,
                width * 100.0
            ));
            continue;
        }
        let score = 0.2 + 0.4 * (1.0 - width / g.max_opening_m);
        out.grasps.push(planned(
            tcp,
            Approach::TopDown,
            width,
            score,
            GripperKind::Franka,
            world_from_object,
            size_m,
        ));
    }
    if out.grasps.is_empty() {
        let slid = PinchSite { world_from_object, size_m, above: &above, tips, g, pre_grasp_m };
        slid.sections(&mut out);
    }
    out.grasps.sort_by(|x, y| y.score.total_cmp(&x.score));
    out
}

/// Step between the offsets along the box at which a slid pinch is tried, m.
pub const PINCH_STEP_M: f64 = 0.01;
/// Fewest observed points of the object between the pads for a slid pinch.
pub const PINCH_MIN_POINTS: usize = 10;
/// Least height of the object a slid pinch's section fills between the pads, m: the squeeze of a
/// narrow section needs more of the object's side than the centred pinch's [`PINCH_MIN_OVERLAP_M`]
/// on a domino's whole face — a scissors blade 6 mm thick, 4 mm of it above the fingertips, slips
/// out from under the pads (0 of 3 lifted on grasp-validation-60).
pub const PINCH_SECTION_MIN_M: f64 = 0.006;
/// How near its widest point the object's section must come to count as under a pad, m.
pub const PINCH_CONTACT_M: f64 = 0.003;
/// How much of the pads' width, and of the height the object fills between them, the patch under a
/// pad must span in a slid pinch: a side parallel to the pad spans both; a round or tapered one
/// (a can's rim closed on across a chord, a wedge) touches along a line, turned away from the
/// closing axis, and the squeeze drives it out of the pads.
pub const PINCH_PATCH: f64 = 0.5;

/// Where [`plan_pinch`] pinches: the box, the observed points above the fingertips, the
/// fingertips' height, and the hand.
struct PinchSite<'a> {
    world_from_object: &'a Pose,
    size_m: &'a Vector3<f64>,
    above: &'a [Vector3<f64>],
    tips: f64,
    g: &'a GripperSpec,
    pre_grasp_m: f64,
}

impl PinchSite<'_> {
    /// Slid pinches, for a flat object no pinch at its box's centre takes (a box cutter whose
    /// middle the view shows hollow, a phone whose box is wider than the hand turned 30°): top-down
    /// across each closing axis of [`top_down_closings`], the pads centred on the box's vertical
    /// plane along that axis, slid along their own axis in steps of [`PINCH_STEP_M`] (the centre
    /// first) — closing on the **section the view shows** there, not on the box: twice the
    /// farthest observed point of the object (inside the box, above the fingertips) from that plane
    /// within the pads' width and depth (the near side's silhouette stands for the far side no view
    /// sees). Kept where at least [`PINCH_MIN_POINTS`] points lie between the pads, filling
    /// [`PINCH_SECTION_MIN_M`] of their depth, the section's
    /// widest part spans [`PINCH_PATCH`] of the pads' width and of the height it fills (a side the
    /// pad lies flat against), and the hand meets no more than [`COLLISION_POINTS`] observed points
    /// above the fingertips. Ranked `0.4·(1 − width / max_opening) − 0.2·|offset| / reach`
    /// (the middle first, where the weight hangs least off the pads).
    fn sections(&self, out: &mut Plan) {
        let (r, c, g) = (&self.world_from_object.rotation, self.world_from_object.translation_m, self.g);
        let inv = self.world_from_object.inverse();
        let (d, w) = (g.finger_depth_m, g.finger_width_m);
        let object: Vec<Vector3<f64>> = self
            .above
            .iter()
            .filter(|p| {
                let q = inv.transform_point(&(**p).into()).coords;
                p.z <= self.tips + d
                    && (0..3).all(|k| q[k].abs() <= self.size_m[k] / 2.0 + COLLISION_MARGIN_M)
            })
            .copied()
            .collect();
        let spread = |v: &mut dyn Iterator<Item = f64>| {
            let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)));
            (hi - lo).max(0.0)
        };
        let mut tried = 0;
        for (_, closing) in top_down_closings(r) {
            let along = closing.cross(&Vector3::z());
            let reach = (half_extent(r, self.size_m, &along) - w / 2.0).max(0.0);
            let n = (reach / PINCH_STEP_M).floor() as i64;
            // (across, along, height) of the object's points, in order along the pads' axis.
            let mut local: Vec<[f64; 3]> = object
                .iter()
                .map(|p| {
                    let q = p - c;
                    [q.dot(&closing), q.dot(&along), p.z]
                })
                .collect();
            local.sort_by(|a, b| a[1].total_cmp(&b[1]));
            for k in std::iter::once(0).chain((1..=n).flat_map(|k| [k, -k])) {
                let offset = k as f64 * PINCH_STEP_M;
                let half_pad = w / 2.0 + COLLISION_MARGIN_M;
                let lo = local.partition_point(|q| q[1] < offset - half_pad);
                let hi = local.partition_point(|q| q[1] <= offset + half_pad);
                let section: Vec<&[f64; 3]> = local[lo..hi].iter().collect();
                if section.len() < PINCH_MIN_POINTS {
                    continue;
                }
                tried += 1;
                let half = section.iter().map(|q| q[0].abs()).fold(0.0, f64::max);
                let width = 2.0 * half;
                if width_refused("", width, g).is_some() {
                    continue;
                }
                let filled = spread(&mut section.iter().map(|q| q[2]));
                if filled < PINCH_SECTION_MIN_M {
                    continue;
                }
                let side: Vec<&&[f64; 3]> =
                    section.iter().filter(|q| q[0].abs() >= half - PINCH_CONTACT_M).collect();
                if spread(&mut side.iter().map(|q| q[1])) < PINCH_PATCH * w
                    || spread(&mut side.iter().map(|q| q[2])) < PINCH_PATCH * filled
                {
                    continue;
                }
                let origin = c + along * offset;
                let tcp =
                    tcp_frame(closing, -Vector3::z(), Vector3::new(origin.x, origin.y, self.tips + d / 2.0));
                if points_in_hand(&tcp, self.above, g, self.pre_grasp_m, width) > COLLISION_POINTS {
                    continue;
                }
                let score =
                    0.4 * (1.0 - width / g.max_opening_m) - 0.2 * offset.abs() / reach.max(PINCH_STEP_M);
                out.grasps.push(planned(
                    tcp,
                    Approach::TopDown,
                    width,
                    score,
                    GripperKind::Franka,
                    self.world_from_object,
                    self.size_m,
                ));
            }
        }
        if out.grasps.is_empty() {
            out.rejected.push(format!(
                "pinch slid along it: none of {tried} sections the view shows is narrow, even and free enough"
            ));
        }
    }
}

/// Edge margin between the cup's lip and a face's border, m.
pub const CUP_EDGE_MARGIN_M: f64 = 0.005;

/// Observed points inside the suction tool swept from the pre-grasp to the face (TCP at the face).
fn points_in_tool(tcp: &Pose, cloud: &[Vector3<f64>], s: &SuctionSpec, pre_grasp_m: f64) -> usize {
    let inv = tcp.inverse();
    let radius = s.tool_radius_m.max(s.cup_radius_m) + COLLISION_MARGIN_M;
    let back = pre_grasp_m + s.bellows_m + s.tool_length_m;
    cloud
        .iter()
        .filter(|p| {
            let q = inv.transform_point(&(**p).into()).coords;
            q.z <= -0.015 && q.z >= -back && q.xy().norm() <= radius
        })
        .count()
}

/// Room for depth noise over a cup's `seal_flatness_m` in the largest deviation (90th percentile)
/// of the observed points on the lip's circle from their plane, m (the flat cup: 4 mm in all).
pub const OBSERVED_LIP_ROOM_M: f64 = 0.0025;

/// What the observed points say of a cup at `tcp` (lip centre, axis z into the surface): `Ok(d)`, the
/// observed lip plane's offset along the axis at the centre, or why the cup would not seal there. The
/// points within 4 cm of the face plane are split into the lip's annulus (radius −4 mm to +2 mm) and
/// the inside. The annulus must be seen in at least 8 of 12 sectors (two thirds) and fit a plane
/// within `seal_flatness_m` plus [`OBSERVED_LIP_ROOM_M`] (90th percentile) tilted at most
/// `seal_max_tilt_deg`; the inside must be seen (3 points or more) with at most a tenth of its points
/// more than 1 cm behind the lip plane (a hole, an open mug) and its 90th percentile rising into the
/// cup by at most `cup_depth_m`.
fn observed_seal(tcp: &Pose, cloud: &[Vector3<f64>], s: &SuctionSpec) -> Result<f64, String> {
    let inv = tcp.inverse();
    let r = s.cup_radius_m;
    let mut ring = Vec::new();
    let mut inside = Vec::new();
    let mut sectors = [false; 12];
    for p in cloud {
        let q = inv.transform_point(&(*p).into()).coords;
        if q.z.abs() > 0.04 {
            continue;
        }
        let rho = q.xy().norm();
        if rho <= r + 0.002 && rho >= r - 0.004 {
            let a = q.y.atan2(q.x) + std::f64::consts::PI;
            sectors[((a / std::f64::consts::TAU * 12.0) as usize).min(11)] = true;
            ring.push(q);
        } else if rho < r - 0.004 {
            inside.push(q);
        }
    }
    let seen = sectors.iter().filter(|x| **x).count();
    if seen < 8 || inside.len() < 3 {
        return Err(format!(
            "the surface under the cup is not seen ({seen} of 12 lip sectors, {} points inside)",
            inside.len()
        ));
    }
    let Some(c) = posebench_core::lip_plane(ring.iter().copied()) else {
        return Err("degenerate surface under the cup".into());
    };
    let plane = |q: &Vector3<f64>| c.x * q.x + c.y * q.y + c.z;
    let p90 = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[((v.len() as f64 * 0.9) as usize).min(v.len() - 1)]
    };
    let residual = p90(ring.iter().map(|q| (q.z - plane(q)).abs()).collect());
    if residual > s.seal_flatness_m + OBSERVED_LIP_ROOM_M {
        return Err(format!("the observed lip is not closed: {:.1} mm from a plane", residual * 1e3));
    }
    let tilt_deg = c.xy().norm().atan().to_degrees();
    if tilt_deg > s.seal_max_tilt_deg {
        return Err(format!("the observed surface is tilted {tilt_deg:.0}° from the cup's axis"));
    }
    // The lip must follow the tilt within the stroke: across its diameter the plane rises 2r·tan.
    let span = 2.0 * r * c.xy().norm();
    if span > s.bellows_m {
        return Err(format!(
            "the observed surface is tilted {tilt_deg:.0}°: the lip would have to conform over {:.1} mm, beyond the stroke",
            span * 1e3
        ));
    }
    let behind = inside.iter().filter(|q| q.z - plane(q) > 0.01).count();
    if behind * 10 > inside.len() {
        return Err(format!(
            "a hole or opening under the cup ({behind} of {} points inside lie behind the lip)",
            inside.len()
        ));
    }
    let rise = p90(inside.iter().map(|q| plane(q) - q.z).collect());
    if rise > s.cup_depth_m {
        return Err(format!("the observed surface rises {:.1} mm into the cup", rise * 1e3));
    }
    Ok(c.z)
}

/// Plans grasps of the cup `s` (of gripper `kind`) on a box at `world_from_object` with full sides
/// `size_m` (both predicted), against the observed points `cloud_world` (which must also say the cup
/// would seal).
pub fn plan_suction(
    kind: GripperKind,
    world_from_object: &Pose,
    size_m: &Vector3<f64>,
    cloud_world: &[Vector3<f64>],
    s: &SuctionSpec,
    pre_grasp_m: f64,
) -> Plan {
    suction_plan(kind, world_from_object, size_m, cloud_world, s, pre_grasp_m, true)
}

/// A cup placement: where the lip's centre goes, the surface's outward normal there (the cup
/// approaches against it), from above or the side, the box's narrowest width across it and its name.
struct CupPlacement {
    name: String,
    approach: Approach,
    face: Vector3<f64>,
    normal: Vector3<f64>,
    width: f64,
}

/// Largest angle from up of a face a cup is planned on from above, degrees.
pub const CUP_UP_FACE_DEG: f64 = 30.0;
/// Largest angle from up of a leaning face (a carton propped against a bin's wall, a phone against
/// its neighbour) on which a rigid-lipped cup (`SuctionSpec::side_faces`: the flat cup, the pad) is
/// planned along the face's normal, degrees. Not the bellows: held off the vertical, its folds let
/// the load sag and peel (on grasp-validation-60 the bellows on such faces lifted 11 of 20 and
/// peeled the rest; the flat cup and the pad 22 of 30).
pub const CUP_LEANING_FACE_DEG: f64 = 60.0;

/// The cup placements of [`suction_plan`] on a box, before any test: the centre of each face turned
/// up (or, with `side_faces`, leaning or sideways), and straight down over the centre where no face
/// is turned up.
fn cup_placements(world_from_object: &Pose, size_m: &Vector3<f64>, s: &SuctionSpec) -> Vec<CupPlacement> {
    let r = &world_from_object.rotation;
    let c = world_from_object.translation_m;
    let mut out = Vec::new();
    let mut any_up = false;
    for k in 0..3 {
        for sign in [1.0, -1.0] {
            let n = r.matrix().column(k) * sign;
            let approach = if n.z >= CUP_UP_FACE_DEG.to_radians().cos() {
                any_up = true;
                Approach::SuctionTop
            } else if s.side_faces && n.z >= CUP_LEANING_FACE_DEG.to_radians().cos() {
                Approach::SuctionTop
            } else if s.side_faces && n.z.abs() <= 20f64.to_radians().sin() {
                Approach::SuctionSide
            } else {
                continue;
            };
            let (a, b) = ((k + 1) % 3, (k + 2) % 3);
            out.push(CupPlacement {
                name: format!("cup on face {}{}", if sign > 0.0 { "+" } else { "-" }, ['x', 'y', 'z'][k]),
                approach,
                face: c + n * (size_m[k] / 2.0),
                normal: n.into_owned(),
                width: size_m[a].min(size_m[b]),
            });
        }
    }
    if !any_up {
        let [a, b] = horizontal_axes(r);
        out.push(CupPlacement {
            name: "cup straight down (no face turned up)".into(),
            approach: Approach::SuctionTop,
            face: c + Vector3::z() * half_extent(r, size_m, &Vector3::z()),
            normal: Vector3::z(),
            width: 2.0 * half_extent(r, size_m, &a).min(half_extent(r, size_m, &b)),
        });
    }
    out
}

/// The cup placements on a box free of observed points; with `observe_surface`, only those where the
/// observed points also say the cup would seal (the planner), otherwise whatever they say of the seal
/// (the evaluation-side label, which judges the seal on the true surface instead).
fn suction_plan(
    kind: GripperKind,
    world_from_object: &Pose,
    size_m: &Vector3<f64>,
    cloud_world: &[Vector3<f64>],
    s: &SuctionSpec,
    pre_grasp_m: f64,
    observe_surface: bool,
) -> Plan {
    let c = world_from_object.translation_m;
    let near = near_tool(cloud_world, &c, size_m, s, pre_grasp_m);
    let need = 2.0 * (s.cup_radius_m + CUP_EDGE_MARGIN_M);
    let mut out = Plan::default();
    for CupPlacement { name, approach, face, normal: n, width } in
        cup_placements(world_from_object, size_m, s)
    {
        let up = n.z;
        if width < need {
            out.rejected.push(format!(
                "{name}: face {:.1} cm wide, the cup needs {:.1} cm",
                width * 100.0,
                need * 100.0
            ));
            continue;
        }
        let z = -n;
        let across = if z.z.abs() < 0.9 { z.cross(&Vector3::z()) } else { z.cross(&Vector3::x()) };
        let x = across.normalize();
        let y = z.cross(&x);
        let tcp =
            Pose::new(Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z])), face);
        let hits = points_in_tool(&tcp, &near, s, pre_grasp_m);
        if hits > COLLISION_POINTS {
            out.rejected.push(format!("{name}: the tool would collide with {hits} observed points"));
            continue;
        }
        // With observed points, the cup goes where they say the surface is, if they say it seals.
        let tcp = if cloud_world.is_empty() || !observe_surface {
            tcp
        } else {
            match observed_seal(&tcp, &near, s) {
                Ok(d) => Pose::new(tcp.rotation, tcp.translation_m + z * d),
                Err(why) => {
                    out.rejected.push(format!("{name}: {why}"));
                    continue;
                }
            }
        };
        let base = if approach == Approach::SuctionTop { 1.0 } else { 0.6 };
        let score = base + 0.2 * (width / (4.0 * s.cup_radius_m)).min(1.0) + 0.2 * up.abs();
        out.grasps.push(planned(tcp, approach, width, score, kind, world_from_object, size_m));
    }
    out.grasps.sort_by(|x, y| y.score.total_cmp(&x.score));
    out
}

/// Plans grasps of one gripper kind.
pub fn plan_kind(
    kind: GripperKind,
    set: &GripperSet,
    world_from_object: &Pose,
    size_m: &Vector3<f64>,
    cloud_world: &[Vector3<f64>],
    pre_grasp_m: f64,
) -> Plan {
    match Tool::of(kind, set) {
        Tool::Jaw(g) => {
            let mut p = plan(world_from_object, size_m, cloud_world, g, pre_grasp_m);
            for x in &mut p.grasps {
                x.gripper = kind;
            }
            p
        }
        Tool::Suction(cup) => plan_suction(kind, world_from_object, size_m, cloud_world, cup, pre_grasp_m),
    }
}

/// Plans with a run's gripper choice: the first kind of `choice` (in its order) with a feasible
/// grasp gives the plan; with none, the rejections of every kind tried, each named.
pub fn plan_choice(
    choice: GripperChoice,
    set: &GripperSet,
    world_from_object: &Pose,
    size_m: &Vector3<f64>,
    cloud_world: &[Vector3<f64>],
    pre_grasp_m: f64,
) -> Plan {
    plan_choice_where(choice, set, world_from_object, size_m, cloud_world, pre_grasp_m, None)
}

/// Which approaches a pick allows (`plan_choice_where`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Approaches {
    /// From above only: top-down jaws and a cup on an upward face. Into an open drawer, a
    /// horizontal approach at the object's height meets the tray's walls (the walls are in the
    /// observed points only where a view sees them).
    FromAbove,
}

impl Approaches {
    fn allows(self, a: Approach) -> bool {
        match self {
            Approaches::FromAbove => matches!(a, Approach::TopDown | Approach::SuctionTop),
        }
    }
}

/// [`plan_choice`] with, when `only` is given, the other approaches dropped from each kind's plan
/// before it is judged (so a kind left with none hands over to the next, as one with no feasible
/// grasp does); each dropped grasp is listed among the rejections.
pub fn plan_choice_where(
    choice: GripperChoice,
    set: &GripperSet,
    world_from_object: &Pose,
    size_m: &Vector3<f64>,
    cloud_world: &[Vector3<f64>],
    pre_grasp_m: f64,
    only: Option<Approaches>,
) -> Plan {
    let mut rejected = Vec::new();
    for stage in Stage::of(choice) {
        let mut p = stage.plan(choice, set, world_from_object, size_m, cloud_world, pre_grasp_m);
        if let Some(only) = only {
            let (kept, dropped): (Vec<Grasp>, Vec<Grasp>) =
                p.grasps.into_iter().partition(|g| only.allows(g.approach));
            p.grasps = kept;
            p.rejected
                .extend(dropped.iter().map(|g| format!("{:?} approach not allowed ({only:?})", g.approach)));
        }
        if !p.grasps.is_empty() {
            return p;
        }
        if choice.kinds().len() == 1 && stage != Stage::Pinch {
            rejected = p.rejected;
        } else {
            rejected.extend(p.rejected.into_iter().map(|r| format!("{stage}: {r}")));
        }
    }
    Plan { grasps: Vec::new(), rejected }
}

/// One step of a gripper choice's planning: a kind's own planner, or the pinch of its jaws.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    /// [`plan_kind`].
    Kind(GripperKind),
    /// [`plan_pinch`] with each jaw kind of the choice, in order: the first with a pinch.
    Pinch,
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stage::Kind(k) => write!(f, "{k}"),
            Stage::Pinch => f.write_str("pinch"),
        }
    }
}

impl Stage {
    /// A choice's steps: its jaw kinds, then (with a jaw among them) the pinch, then its cups —
    /// a flat object no jaw takes otherwise is pinched before a cup is tried on it.
    fn of(choice: GripperChoice) -> Vec<Stage> {
        let kinds = choice.kinds();
        let mut out: Vec<Stage> = kinds.iter().filter(|k| !k.is_cup()).map(|&k| Stage::Kind(k)).collect();
        if !out.is_empty() {
            out.push(Stage::Pinch);
        }
        out.extend(kinds.iter().filter(|k| k.is_cup()).map(|&k| Stage::Kind(k)));
        out
    }

    fn is_cup(self) -> bool {
        matches!(self, Stage::Kind(k) if k.is_cup())
    }

    fn plan(
        self,
        choice: GripperChoice,
        set: &GripperSet,
        world_from_object: &Pose,
        size_m: &Vector3<f64>,
        cloud_world: &[Vector3<f64>],
        pre_grasp_m: f64,
    ) -> Plan {
        match self {
            Stage::Kind(k) => plan_kind(k, set, world_from_object, size_m, cloud_world, pre_grasp_m),
            Stage::Pinch => plan_pinches(choice, set, world_from_object, size_m, cloud_world, pre_grasp_m),
        }
    }
}

/// The pinch step of a gripper choice ([`plan_pinch`]): its jaw kinds in order, the first with a
/// pinch; with none, each kind's rejections, named.
fn plan_pinches(
    choice: GripperChoice,
    set: &GripperSet,
    world_from_object: &Pose,
    size_m: &Vector3<f64>,
    cloud_world: &[Vector3<f64>],
    pre_grasp_m: f64,
) -> Plan {
    let mut rejected = Vec::new();
    for &kind in choice.kinds() {
        let Tool::Jaw(g) = Tool::of(kind, set) else { continue };
        let mut p = plan_pinch(world_from_object, size_m, cloud_world, g, pre_grasp_m);
        for x in &mut p.grasps {
            x.gripper = kind;
        }
        if !p.grasps.is_empty() {
            return p;
        }
        rejected.extend(p.rejected.into_iter().map(|r| format!("{kind}: {r}")));
    }
    Plan { grasps: Vec::new(), rejected }
}

/// Largest cosine between the object's believed up direction and a jaw's closing axis (or the
/// cup's axis, into the object) for a grasp that can set the object down upright ([`can_place`]).
pub const PLACE_AXIS_COS: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// Whether a grasp lets the place stage set the object down upright when `up` is the object's
/// believed up direction (world): turned so that `up` points up, a jaw that closes within 45° of it
/// has a finger under the object and a cup within 45° of pushing up on it is under the object —
/// either stands between the object and the table.
pub fn can_place(grasp: &Grasp, up: &Vector3<f64>) -> bool {
    let r = grasp.world_from_tcp.rotation;
    match grasp.gripper {
        k if k.is_cup() => (r * Vector3::z()).dot(up) < PLACE_AXIS_COS,
        _ => (r * Vector3::y()).dot(up).abs() < PLACE_AXIS_COS,
    }
}

/// [`plan_choice`] for a pick that is then placed upright: `up` is the object's believed up
/// direction (the prediction's, by the category's symmetry: `SymLabel::nearest_up`). Within each
/// kind the grasps that [`can_place`] come first, in score order; `auto` takes the first jaw kind
/// with such a grasp, and otherwise the kind [`plan_choice`] takes: a cup, whose seal is the
/// least sure hold, is not chosen over a jaw only to place.
pub fn plan_choice_placing(
    choice: GripperChoice,
    set: &GripperSet,
    world_from_object: &Pose,
    size_m: &Vector3<f64>,
    up: &Vector3<f64>,
    cloud_world: &[Vector3<f64>],
    pre_grasp_m: f64,
) -> Plan {
    let mut first: Option<Plan> = None;
    let mut rejected = Vec::new();
    for stage in Stage::of(choice) {
        let jaw = !stage.is_cup();
        if !jaw && first.is_some() {
            break;
        }
        if stage == Stage::Pinch && first.is_some() {
            // A pinch only where no jaw has a grasp at all, placing or not.
            continue;
        }
        let mut p = stage.plan(choice, set, world_from_object, size_m, cloud_world, pre_grasp_m);
        // A stable sort: the score order holds within each half.
        p.grasps.sort_by_key(|g| !can_place(g, up));
        if jaw && p.grasps.first().is_some_and(|g| can_place(g, up)) {
            return p;
        }
        if first.is_none() && !p.grasps.is_empty() {
            first = Some(p);
        } else if first.is_none() {
            if choice.kinds().len() == 1 && stage != Stage::Pinch {
                rejected = p.rejected;
            } else {
                rejected.extend(p.rejected.into_iter().map(|r| format!("{stage}: {r}")));
            }
        }
    }
    first.unwrap_or(Plan { grasps: Vec::new(), rejected })
}

/// Judges a placement of a cup (lip centre, axis into the surface) on the true geometry: `Ok` when
/// it would seal, else why not (`posebench_scenes::grasp::GraspWorld::seals`).
pub type SealOracle<'a> = &'a (dyn Fn(&Pose, &SuctionSpec) -> Result<(), String> + Sync);

/// Why no grasp of a run's gripper choice can take the object, judged from its true box (and, for
/// the cup, with `seals`, its true surface): `None` when one of its kinds can; otherwise each kind's
/// reason (one kind: its reason alone).
pub fn ungraspable_choice(
    choice: GripperChoice,
    set: &GripperSet,
    o: &ObjectInstance,
    cloud_world: &[Vector3<f64>],
    pre_grasp_m: f64,
    seals: Option<SealOracle<'_>>,
) -> Option<String> {
    let mut reasons = Vec::new();
    for &kind in choice.kinds() {
        let why = match Tool::of(kind, set) {
            Tool::Jaw(g) => ungraspable(o, g, cloud_world, pre_grasp_m),
            Tool::Suction(cup) => ungraspable_suction(kind, o, cup, cloud_world, pre_grasp_m, seals),
        };
        match why {
            None => return None,
            Some(w) if choice.kinds().len() == 1 => reasons.push(w),
            Some(w) => reasons.push(format!("{kind}: {w}")),
        }
    }
    // The planner's pinch, from the true box.
    let pinches = plan_pinches(choice, set, &o.world_from_object, &o.size_m, cloud_world, pre_grasp_m);
    if !pinches.grasps.is_empty() {
        return None;
    }
    reasons.extend(pinches.rejected.into_iter().take(2));
    Some(reasons.join("; "))
}

/// Why the cup `s` (of gripper `kind`) cannot take the object, judged from its true box and the
/// observed points (placements free of them) and, with `seals`, on its true surface: no placement
/// seals, or none that seals is seen well enough for the planner's seal test (`observed_seal`, on
/// `cloud_world` where it has points).
pub fn ungraspable_suction(
    kind: GripperKind,
    o: &ObjectInstance,
    s: &SuctionSpec,
    cloud_world: &[Vector3<f64>],
    pre_grasp_m: f64,
    seals: Option<SealOracle<'_>>,
) -> Option<String> {
    let from_truth = suction_plan(kind, &o.world_from_object, &o.size_m, cloud_world, s, pre_grasp_m, false);
    if !from_truth.grasps.is_empty() {
        // Without a seal oracle, a placement free of observed points is enough.
        let seals = seals?;
        let near = near_tool(cloud_world, &o.world_from_object.translation_m, &o.size_m, s, pre_grasp_m);
        let mut why = Vec::new();
        let mut unseen = Vec::new();
        for g in &from_truth.grasps {
            if let Err(e) = seals(&g.world_from_tcp, s) {
                why.push(e);
                continue;
            }
            // It seals; the view must also show the surface it seals on, as the planner needs it
            // to (`observed_seal`): a seal that no view of perfect depth can confirm is no grasp a
            // planner could choose, whatever the pose estimate.
            match observed_seal(&g.world_from_tcp, &near, s) {
                Err(e) if !cloud_world.is_empty() => unseen.push(e),
                _ => return None,
            }
        }
        if !unseen.is_empty() {
            return Some(format!("its seal is not seen: {}", unseen.join("; ")));
        }
        return Some(format!("no seal on its true surface: {}", why.join("; ")));
    }
    if from_truth.rejected.iter().all(|r| r.contains("wide, the cup needs")) {
        return Some(format!(
            "too small for the cup: no face of it {:.1} cm wide",
            2.0 * (s.cup_radius_m + CUP_EDGE_MARGIN_M) * 100.0
        ));
    }
    let colliding = from_truth.rejected.iter().filter(|r| r.contains("collide")).count();
    Some(format!(
        "blocked: no collision-free cup placement even from the true box ({colliding} of {} faces hit observed points)",
        from_truth.rejected.len()
    ))
}

/// Why no grasp of this gripper can take the object, judged from its true box (an evaluation-side
/// label, never used for planning): every horizontal extent too wide for the opening or too thin
/// for the success test, too flat for the pads, or — given the observed points `cloud_world` —
/// no candidate even from the true box is free of collisions (blocked by its neighbours or the
/// shelf above).
pub fn ungraspable(
    o: &ObjectInstance,
    g: &GripperSpec,
    cloud_world: &[Vector3<f64>],
    pre_grasp_m: f64,
) -> Option<String> {
    // What the planner would do from the true box; the reasons below say why it finds nothing.
    let from_truth = plan(&o.world_from_object, &o.size_m, cloud_world, g, pre_grasp_m);
    if !from_truth.grasps.is_empty() {
        return None;
    }
    let r = &o.world_from_object.rotation;
    let [a, b] = horizontal_axes(r);
    let wa = 2.0 * half_extent(r, &o.size_m, &a);
    let wb = 2.0 * half_extent(r, &o.size_m, &b);
    let h = 2.0 * half_extent(r, &o.size_m, &Vector3::z());
    let limit = g.max_opening_m - 2.0 * WIDTH_CLEARANCE_M;
    if wa.min(wb) > limit {
        return Some(format!(
            "too wide: narrowest horizontal extent {:.1} cm > {:.1} cm usable opening",
            wa.min(wb) * 100.0,
            limit * 100.0
        ));
    }
    if wa.max(wb) < MIN_WIDTH_FRACTION * g.max_opening_m {
        return Some(format!(
            "too thin: widest horizontal extent {:.1} mm < {:.1} mm",
            wa.max(wb) * 1e3,
            MIN_WIDTH_FRACTION * g.max_opening_m * 1e3
        ));
    }
    if h < SUPPORT_CLEARANCE_M + MIN_OVERLAP_M {
        return Some(format!(
            "too flat: {:.1} cm tall, the pads need {:.1} cm",
            h * 100.0,
            (SUPPORT_CLEARANCE_M + MIN_OVERLAP_M) * 100.0
        ));
    }
    let colliding = from_truth.rejected.iter().filter(|r| r.contains("collide")).count();
    if colliding == 0 {
        // Tips kept 1 cm above the box's bottom where no support is seen under it, or widths.
        let why = if from_truth.rejected.iter().any(|r| r.contains("too flat")) {
            format!("too flat: {:.1} cm tall, and no support seen under it for the tips", h * 100.0)
        } else {
            format!("no feasible grasp even from the true box: {}", from_truth.rejected.join("; "))
        };
        return Some(why);
    }
    Some(format!(
        "blocked: no collision-free grasp even from the true box ({colliding} of {} candidates hit observed points)",
        from_truth.rejected.len()
    ))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    fn upright(yaw: f64, centre: Vector3<f64>) -> Pose {
        // Object frame y-up: rotate y to world z, then yaw about z.
        let to_z = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        Pose::new(Rotation3::from_axis_angle(&Vector3::z_axis(), yaw) * to_z, centre)
    }

    #[test]
    fn a_can_on_a_table_gets_a_top_down_grasp_across_its_narrow_side() {
        let g = GripperSpec::default();
        let pose = upright(0.3, Vector3::new(0.1, 0.2, 0.06));
        let size = Vector3::new(0.06, 0.12, 0.10);
        let plan = plan(&pose, &size, &[], &g, 0.1);
        let best = &plan.grasps[0];
        assert_eq!(best.approach, Approach::TopDown);
        assert!((best.width_m - 0.06).abs() < 1e-9, "{}", best.width_m);
        // TCP frame is a proper rotation with z pointing down.
        let m = best.world_from_tcp.rotation.matrix();
        assert!((m.determinant() - 1.0).abs() < 1e-9);
        assert!((m[(2, 2)] + 1.0).abs() < 1e-9);
        // Palm 5 mm above the top (0.12 m): TCP at 0.12 − 0.025 + 0.005.
        assert!((best.world_from_tcp.translation_m.z - 0.10).abs() < 1e-9);
    }

    #[test]
    fn a_box_too_wide_for_the_hand_has_no_grasp_and_says_why() {
        let g = GripperSpec::default();
        let plan =
            plan(&upright(0.0, Vector3::new(0.0, 0.0, 0.1)), &Vector3::new(0.2, 0.2, 0.15), &[], &g, 0.1);
        assert!(plan.grasps.is_empty());
        assert!(!plan.rejected.is_empty(), "a rejected plan says why");
        assert!(plan.rejected.iter().all(|r| r.contains("wide")), "{:?}", plan.rejected);
    }

    /// A free zero-shot object of a category at a pose, with its box and mass (instance id 1).
    fn instance(
        category: &str,
        world_from_object: Pose,
        size_m: Vector3<f64>,
        mass_kg: f64,
    ) -> ObjectInstance {
        ObjectInstance {
            instance_id: 1,
            category: category.into(),
            model_id: "m".into(),
            world_from_object,
            size_m,
            symmetry: Default::default(),
            split: posebench_core::Split::ZeroShot,
            material: Default::default(),
            mass_kg,
            settle: Default::default(),
            attached_to: None,
        }
    }

    /// Points of a horizontal surface at height `z` on a 5 mm grid over `[x0, x1] × [y0, y1]`.
    fn surface(z: f64, x0: f64, x1: f64, y0: f64, y1: f64) -> Vec<Vector3<f64>> {
        let n = |a: f64, b: f64| ((b - a) / 0.005).round() as i32;
        (0..=n(x0, x1))
            .flat_map(|i| {
                (0..=n(y0, y1))
                    .map(move |j| Vector3::new(x0 + 0.005 * f64::from(i), y0 + 0.005 * f64::from(j), z))
            })
            .collect()
    }

    #[test]
    fn a_tilted_object_is_gripped_above_the_table_its_box_reaches_under() {
        let g = GripperSpec::default();
        // A 5 × 2.5 × 5 cm box tipped 30° about world x: its box reaches 1 cm below the table
        // (z 0.75) it lies on, and it is too low for the palm to bound the fingers.
        let tilt = Rotation3::from_axis_angle(&Vector3::x_axis(), 30f64.to_radians());
        let mut pose = upright(0.0, Vector3::zeros());
        pose.rotation = tilt * pose.rotation;
        let size = Vector3::new(0.05, 0.025, 0.05);
        let hz = half_extent(&pose.rotation, &size, &Vector3::z());
        pose.translation_m = Vector3::new(0.0, 0.0, 0.74 + hz);
        let tips = |p: &Plan| {
            let best = p.grasps.iter().find(|x| x.approach == Approach::TopDown).expect("a top-down grasp");
            best.world_from_tcp.translation_m.z - g.finger_depth_m / 2.0
        };
        let blind = plan(&pose, &size, &[], &g, 0.1);
        assert!((tips(&blind) - 0.75).abs() < 1e-9, "{}", tips(&blind));
        // The table seen on the camera's side only (the far side hidden behind the object).
        let table = surface(0.75, -0.12, 0.12, -0.12, 0.0);
        let support = observed_support_z(&pose.rotation, &size, &pose.translation_m, &table);
        assert!((support.unwrap() - 0.75).abs() < 1e-9, "{support:?}");
        let seen = plan(&pose, &size, &table, &g, 0.1);
        assert!(tips(&seen) >= 0.755 - 1e-9, "{}", tips(&seen));
    }

    #[test]
    fn the_support_is_the_lowest_dense_layer_around_the_object() {
        let pose = upright(0.0, Vector3::new(0.0, 0.0, 0.80));
        let size = Vector3::new(0.04, 0.10, 0.04);
        // The table at 0.75 on one side; a neighbour's top at 0.78 on the other (denser); the
        // neighbour's side, a wall of points over 0.75–0.79, spreads over many layers.
        let mut cloud = surface(0.75, -0.07, 0.07, -0.07, -0.03);
        cloud.extend(surface(0.78, -0.07, 0.07, 0.025, 0.07));
        cloud.extend(
            (0..80).map(|k| Vector3::new(0.03, -0.02 + 0.0005 * f64::from(k), 0.75 + 0.0005 * f64::from(k))),
        );
        let support = observed_support_z(&pose.rotation, &size, &pose.translation_m, &cloud);
        assert!((support.unwrap() - 0.75).abs() < 1e-9, "{support:?}");
        // Nothing dense enough: no support.
        assert_eq!(observed_support_z(&pose.rotation, &size, &pose.translation_m, &cloud[..5]), None);
    }

    #[test]
    fn a_marker_lying_on_a_seen_table_is_held_down_to_the_tables_clearance() {
        let g = GripperSpec::default();
        // A marker (1.6 cm across, 12 cm long) lying on a table at z 0.75: too flat for tips kept
        // 1 cm above its box's bottom, held by its lower half too when the table is seen around it.
        let lying = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.2);
        let size = Vector3::new(0.12, 0.016, 0.016);
        let pose = Pose::new(lying, Vector3::new(0.0, 0.0, 0.75 + 0.008));
        let blind = plan(&pose, &size, &[], &g, 0.1);
        assert!(blind.grasps.is_empty(), "{:?}", blind.grasps);
        assert!(blind.rejected.iter().any(|r| r.contains("too flat")), "{:?}", blind.rejected);
        let table = surface(0.75, -0.12, 0.12, -0.12, 0.12)
            .into_iter()
            .filter(|p| p.x.abs() > 0.07 || p.y.abs() > 0.02)
            .collect::<Vec<_>>();
        let seen = plan(&pose, &size, &table, &g, 0.1);
        let best = seen.grasps.first().expect("a grasp with the table seen");
        let tips = best.world_from_tcp.translation_m.z - g.finger_depth_m / 2.0;
        assert!((tips - (0.75 + SUPPORT_CLEARANCE_M)).abs() < 1e-9, "tips at {tips}");
        // The label follows: a trial for it with the table seen, "too flat" without.
        let o = instance("marker", pose, size, 0.02);
        assert_eq!(ungraspable(&o, &g, &table, 0.1), None);
        let why = ungraspable(&o, &g, &[], 0.1).unwrap();
        assert!(why.starts_with("too flat"), "{why}");
    }

    #[test]
    fn a_domino_lying_on_a_seen_table_is_pinched_only_where_nothing_else_takes_it() {
        let set = GripperSet::default();
        let g = &set.franka;
        // A domino (5 × 2.5 × 0.6 cm) lying on a table at z 0.75, the table seen around it.
        let size = Vector3::new(0.05, 0.025, 0.006);
        let pose =
            Pose::new(Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3), Vector3::new(0.0, 0.0, 0.753));
        let inv = pose.inverse();
        let on_box = |p: &Vector3<f64>, margin: f64| {
            let q = inv.transform_point(&(*p).into()).coords;
            q.x.abs() <= size.x / 2.0 + margin && q.y.abs() <= size.y / 2.0 + margin
        };
        // The table around it, and its top on a 2.5 mm grid (`strip`: only its middle 8 mm across).
        let seen = |strip: bool| -> Vec<Vector3<f64>> {
            let mut out: Vec<Vector3<f64>> =
                surface(0.75, -0.12, 0.12, -0.12, 0.12).into_iter().filter(|p| !on_box(p, 0.002)).collect();
            for i in -10..=10 {
                for j in -5..=5 {
                    let (x, y) = (f64::from(i) * 0.0025, f64::from(j) * 0.0025);
                    if !strip || y.abs() <= 0.004 {
                        out.push(pose.transform_point(&Vector3::new(x, y, 0.003).into()).coords);
                    }
                }
            }
            out
        };
        let table = seen(false);
        assert!(plan(&pose, &size, &table, g, 0.1).grasps.is_empty(), "too flat for the pads' 1 cm");
        let pinch = plan_pinch(&pose, &size, &table, g, 0.1);
        let best = pinch.grasps.first().expect("a pinch");
        let tips = best.world_from_tcp.translation_m.z - g.finger_depth_m / 2.0;
        assert!((tips - (0.75 + PINCH_CLEARANCE_M)).abs() < 1e-9, "tips at {tips}");
        assert!((best.width_m - 0.025).abs() < 1e-9, "across its narrow side: {}", best.width_m);
        // The choice takes the pinch, with the kind that gave it; the label counts the domino.
        let p = plan_choice(GripperChoice::Auto, &set, &pose, &size, &table, 0.1);
        assert_eq!(p.grasps[0].gripper, GripperKind::Franka);
        assert!(
            (p.grasps[0].world_from_tcp.translation_m.z - best.world_from_tcp.translation_m.z).abs() < 1e-12
        );
        let o = instance("domino", pose, size, 0.01);
        assert_eq!(ungraspable_choice(GripperChoice::Franka, &set, &o, &table, 0.1, None), None);
        // Unseen table: no pinch (the tips could not be set above it).
        let blind = plan_pinch(&pose, &size, &[], g, 0.1);
        assert!(blind.grasps.is_empty() && blind.rejected[0].contains("no support"), "{:?}", blind.rejected);
        // Lying on something 2 cm above the table seen around it: not on the support, no pinch.
        let mut raised = pose;
        raised.translation_m.z += 0.02;
        let off = plan_pinch(&raised, &size, &table, g, 0.1);
        assert!(off.grasps.is_empty(), "{:?}", off.grasps);
        // Seen filling only a third of its width where the pads close (as scissors' shanks between
        // the rings that set their box): no pinch across it.
        let narrow = Vector3::new(-0.3f64.sin(), 0.3f64.cos(), 0.0);
        let across = |x: &Grasp| (x.world_from_tcp.rotation * Vector3::y()).dot(&narrow).abs();
        let thin = plan_pinch(&pose, &size, &seen(true), g, 0.1);
        assert!(thin.grasps.iter().all(|x| across(x) < 0.999), "{:?}", thin.grasps);
        assert!(thin.rejected.iter().any(|r| r.contains("the view shows it")), "{:?}", thin.rejected);
        // A neighbour's points beside its long side, where the fingers closing across the narrow
        // side go down, block those pinches; the ones across its length remain.
        let mut crowded = table.clone();
        crowded
            .extend((0..40).map(|k| narrow * 0.0245 + Vector3::new(0.0, 0.0, 0.752 + 0.0005 * f64::from(k))));
        let left = plan_pinch(&pose, &size, &crowded, g, 0.1);
        assert!(left.grasps.iter().all(|x| across(x) < 0.999), "{:?}", left.grasps);
        assert!(left.grasps.iter().any(|x| across(x) < 1e-9), "{:?}", left.rejected);
        assert!(left.rejected.iter().any(|r| r.contains("collide")), "{:?}", left.rejected);
    }

    #[test]
    fn a_flat_tool_seen_hollow_in_its_middle_is_pinched_where_the_view_shows_it_solid() {
        let set = GripperSet::default();
        let g = &set.franka;
        // A box cutter's box (16 × 3 × 1.2 cm) lying on a table at z 0.75, of which the view shows
        // one end solid: 6 cm of it, 2.4 cm wide (narrower than the box), its top and both sides;
        // the middle and the other end show nothing (a slot, a blade too thin to be seen).
        let yaw = 0.3;
        let seen = |thick: f64| -> (Pose, Vector3<f64>, Vec<Vector3<f64>>) {
            let size = Vector3::new(0.16, 0.03, thick);
            let pose = Pose::new(
                Rotation3::from_axis_angle(&Vector3::z_axis(), yaw),
                Vector3::new(0.0, 0.0, 0.75 + thick / 2.0),
            );
            let inv = pose.inverse();
            let mut out: Vec<Vector3<f64>> = surface(0.75, -0.15, 0.15, -0.15, 0.15)
                .into_iter()
                .filter(|p| {
                    let q = inv.transform_point(&(*p).into()).coords;
                    q.x.abs() > size.x / 2.0 + 0.002 || q.y.abs() > size.y / 2.0 + 0.002
                })
                .collect();
            let top = thick / 2.0;
            for i in 0..=24 {
                let x = 0.02 + f64::from(i) * 0.0025;
                for j in -4..=4 {
                    out.push(pose.transform_point(&Vector3::new(x, f64::from(j) * 0.003, top).into()).coords);
                }
                for k in 0..=((thick / 0.001).round() as i32) {
                    let z = -top + f64::from(k) * 0.001;
                    for y in [-0.012, 0.012] {
                        out.push(pose.transform_point(&Vector3::new(x, y, z).into()).coords);
                    }
                }
            }
            (pose, size, out)
        };
        let (pose, size, cloud) = seen(0.012);
        let p = plan_pinch(&pose, &size, &cloud, g, 0.1);
        assert!(p.rejected.iter().any(|r| r.contains("the view shows it")), "centred: {:?}", p.rejected);
        let best = p.grasps.first().expect("a slid pinch");
        let tips = best.world_from_tcp.translation_m.z - g.finger_depth_m / 2.0;
        assert!((tips - (0.75 + PINCH_CLEARANCE_M)).abs() < 1e-9, "tips at {tips}");
        // Across the narrow side, on the section seen (2.4 cm), not the box's 3 cm; over the solid end.
        assert!((best.width_m - 0.024).abs() < 1e-6, "{}", best.width_m);
        let axis = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        assert!((best.world_from_tcp.rotation * Vector3::y()).dot(&axis).abs() < 1e-9);
        let along = best.world_from_tcp.translation_m.dot(&axis);
        // (the nearest offset with half the pads on it: the centre of the pads 2 cm along).
        assert!((0.019..=0.08).contains(&along), "pads at {along} along it");
        // The label counts it through the same planner.
        let o = instance("box_cutter", pose, size, 0.05);
        assert_eq!(ungraspable_choice(GripperChoice::Franka, &set, &o, &cloud, 0.1, None), None);
        // 6 mm thick, 4 mm of it above the fingertips: too little side for a narrow squeeze.
        let (pose, size, cloud) = seen(0.006);
        let p = plan_pinch(&pose, &size, &cloud, g, 0.1);
        assert!(p.grasps.is_empty(), "{:?}", p.grasps);
        assert!(p.rejected.iter().any(|r| r.contains("slid along it")), "{:?}", p.rejected);
    }

    #[test]
    fn a_can_between_lower_neighbours_is_held_by_its_top_half() {
        let g = GripperSpec::default();
        // A 5 cm can, 12 cm tall, on a table; around it at 2 cm from its sides, boxes 8 cm tall: the
        // fingers of a deep grasp (5 cm) would go down into them, a shallow one stays above them.
        let pose = upright(0.0, Vector3::new(0.0, 0.0, 0.75 + 0.06));
        let size = Vector3::new(0.05, 0.12, 0.05);
        let table = surface(0.75, -0.15, 0.15, -0.15, 0.15);
        let mut cloud = table.clone();
        for z in [0.77, 0.79, 0.81, 0.83] {
            cloud.extend(surface(z, -0.15, 0.15, -0.15, 0.15).into_iter().filter(|p| {
                let (x, y) = (p.x.abs(), p.y.abs());
                x.max(y) > 0.045 && x.max(y) < 0.08
            }));
        }
        let p = plan(&pose, &size, &cloud, &g, 0.1);
        let best = p.grasps.first().expect("a shallow grasp");
        assert_eq!(best.approach, Approach::TopDown);
        let tips = best.world_from_tcp.translation_m.z - g.finger_depth_m / 2.0;
        assert!(tips > 0.83 + 0.005, "tips at {tips}, the neighbours' tops at 0.83");
        assert!(
            p.rejected.iter().any(|r| r.starts_with("top-down across") && r.contains("collide")),
            "{:?}",
            p.rejected
        );
        // Alone on the table, the deep grasp ranks first.
        let alone = plan(&pose, &size, &table, &g, 0.1);
        let deep = alone.grasps.first().unwrap();
        assert!(deep.world_from_tcp.translation_m.z < best.world_from_tcp.translation_m.z - 0.01);
    }

    #[test]
    fn observed_points_where_the_fingers_go_reject_the_candidate() {
        let g = GripperSpec::default();
        let pose = upright(0.0, Vector3::new(0.0, 0.0, 0.06));
        let size = Vector3::new(0.05, 0.12, 0.05);
        let free = plan(&pose, &size, &[], &g, 0.1);
        let best = free.grasps[0].clone();
        // A wall of points where the first finger will be.
        let finger =
            best.world_from_tcp.rotation * Vector3::new(0.0, 0.045, 0.0) + best.world_from_tcp.translation_m;
        let cloud: Vec<Vector3<f64>> =
            (0..10).map(|k| finger + Vector3::new(0.0, 0.0, 0.002 * f64::from(k))).collect();
        let blocked = plan(&pose, &size, &cloud, &g, 0.1);
        // The blocked candidate is gone, the others stay.
        assert!(!blocked.grasps.is_empty() && blocked.grasps.len() < free.grasps.len());
        assert!(blocked.grasps.iter().all(|x| x.world_from_tcp != best.world_from_tcp));
        assert!(blocked.rejected.iter().any(|r| r.contains("collide")), "{:?}", blocked.rejected);
    }

    #[test]
    fn auto_takes_the_small_hand_then_the_wide_one_then_a_cup() {
        let set = GripperSet::default();
        let pick = |size: Vector3<f64>| {
            let pose = upright(0.0, Vector3::new(0.0, 0.0, size.y / 2.0));
            let p = plan_choice(GripperChoice::Auto, &set, &pose, &size, &[], 0.1);
            p.grasps.first().map(|g| (g.gripper, g.approach))
        };
        // A can, a 11 cm box, a 30 cm carton (the pad), an 8 cm tile 1 cm thick with no table seen
        // under it (too flat for the pads, narrower than the pad: the bellows cup).
        assert_eq!(pick(Vector3::new(0.06, 0.12, 0.06)).map(|x| x.0), Some(GripperKind::Franka));
        assert_eq!(pick(Vector3::new(0.11, 0.15, 0.11)).map(|x| x.0), Some(GripperKind::Wide));
        assert_eq!(pick(Vector3::new(0.30, 0.20, 0.30)), Some((GripperKind::Pad, Approach::SuctionTop)));
        assert_eq!(pick(Vector3::new(0.08, 0.01, 0.08)), Some((GripperKind::Bellows, Approach::SuctionTop)));
        // Each planned grasp carries the belief it was planned from.
        let pose = upright(0.0, Vector3::new(0.0, 0.0, 0.1));
        let size = Vector3::new(0.30, 0.20, 0.30);
        let g = plan_choice(GripperChoice::Auto, &set, &pose, &size, &[], 0.1).grasps.remove(0);
        let back = g.world_from_tcp.compose(&g.tcp_from_object.unwrap());
        assert!((back.translation_m - pose.translation_m).norm() < 1e-12);
        assert_eq!(g.object_size_m, Some(size));
        // The cup sits on the top face's centre, its axis down.
        assert!((g.world_from_tcp.translation_m.z - 0.2).abs() < 1e-12);
        assert!((g.world_from_tcp.rotation * Vector3::z() + Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn a_pick_that_places_does_not_hold_a_lying_can_by_its_ends() {
        let set = GripperSet::default();
        // A tuna can (9 cm across, 3.6 cm high) lying on its side: its axis (object y) along world x.
        let size = Vector3::new(0.09, 0.036, 0.09);
        let lying = Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::FRAC_PI_2)
            * upright(0.0, Vector3::zeros()).rotation;
        assert!((lying * Vector3::y() - Vector3::x()).norm() < 1e-9);
        let pose = Pose::new(lying, Vector3::new(0.0, 0.0, 0.045));
        let up = posebench_core::SymmetryGroup::Cylinder(posebench_core::Axis::Y)
            .canonical_label()
            .nearest_up(&pose.rotation);
        assert!((up.abs() - Vector3::x()).norm() < 1e-9, "{up:?}");
        // Picked only: the small hand across its ends (the only span it has).
        let pick = plan_choice(GripperChoice::Auto, &set, &pose, &size, &[], 0.1);
        let g = &pick.grasps[0];
        assert_eq!(g.gripper, GripperKind::Franka);
        assert!(!can_place(g, &up), "closing along {:?}", g.world_from_tcp.rotation * Vector3::y());
        // Picked to be placed upright: the wide hand across its diameter.
        let place = plan_choice_placing(GripperChoice::Auto, &set, &pose, &size, &up, &[], 0.1);
        assert_eq!(place.grasps[0].gripper, GripperKind::Wide);
        assert!(can_place(&place.grasps[0], &up));
        // With the small hand alone there is no such grasp: it is kept, and ranked after none.
        let franka = plan_choice_placing(GripperChoice::Franka, &set, &pose, &size, &up, &[], 0.1);
        assert_eq!(franka.grasps, plan_choice(GripperChoice::Franka, &set, &pose, &size, &[], 0.1).grasps);
        // A cup under the object cannot place it; on top it can.
        let mut cup = place.grasps[0].clone();
        cup.gripper = GripperKind::Suction;
        cup.world_from_tcp =
            Pose::new(Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI), Vector3::zeros());
        assert!(can_place(&cup, &Vector3::z()));
        assert!(!can_place(&cup, &-Vector3::z()));
    }

    #[test]
    fn from_above_drops_the_side_approaches_and_says_so() {
        let set = GripperSet::default();
        // A tall bottle: the small hand plans top-down and side grasps for it.
        let pose = upright(0.4, Vector3::new(0.0, 0.0, 0.15));
        let size = Vector3::new(0.06, 0.30, 0.06);
        let all = plan_choice(GripperChoice::Auto, &set, &pose, &size, &[], 0.1);
        let sides = all.grasps.iter().filter(|g| g.approach == Approach::Side).count();
        assert!(
            sides > 0 && sides < all.grasps.len(),
            "{:?}",
            all.grasps.iter().map(|g| g.approach).collect::<Vec<_>>()
        );
        let above =
            plan_choice_where(GripperChoice::Auto, &set, &pose, &size, &[], 0.1, Some(Approaches::FromAbove));
        assert_eq!(above.grasps.len(), all.grasps.len() - sides);
        assert!(
            above.grasps.iter().all(|g| g.approach == Approach::TopDown && g.gripper == GripperKind::Franka)
        );
        let dropped = above.rejected.iter().filter(|r| r.contains("Side approach not allowed")).count();
        assert_eq!(dropped, sides, "{:?}", above.rejected);
        // No restriction: the same plan as plan_choice.
        let same = plan_choice_where(GripperChoice::Auto, &set, &pose, &size, &[], 0.1, None);
        assert_eq!(same.grasps, all.grasps);
    }

    #[test]
    fn a_carton_is_ungraspable_for_the_hands_but_not_for_auto() {
        let set = GripperSet::default();
        let o = instance(
            "shipping_box",
            upright(0.0, Vector3::new(0.0, 0.0, 0.1)),
            Vector3::new(0.30, 0.20, 0.30),
            1.0,
        );
        let franka = ungraspable_choice(GripperChoice::Franka, &set, &o, &[], 0.1, None).unwrap();
        assert!(franka.starts_with("too wide"), "{franka}");
        let wide = ungraspable_choice(GripperChoice::Wide, &set, &o, &[], 0.1, None).unwrap();
        assert!(wide.starts_with("too wide"), "{wide}");
        assert_eq!(ungraspable_choice(GripperChoice::Auto, &set, &o, &[], 0.1, None), None);
        // A 3 cm cube: too small for the cup, and auto says why for each kind.
        let tiny = ObjectInstance { size_m: Vector3::new(0.03, 0.03, 0.03), ..o };
        let why = ungraspable_choice(GripperChoice::Suction, &set, &tiny, &[], 0.1, None).unwrap();
        assert!(why.starts_with("too small for the cup"), "{why}");
        assert_eq!(
            ungraspable_choice(GripperChoice::Auto, &set, &tiny, &[], 0.1, None),
            None,
            "the hands take it"
        );
    }

    #[test]
    fn a_seal_the_view_does_not_show_is_no_grasp_for_the_label() {
        // A carton too wide for the hands; its true top seals (the oracle says so). Seen on a 2 mm
        // grid over all of the top, the cup takes it; seen only on a strip along one edge (the
        // rest hidden, as a grazing or occluded view hides it), no planner could choose the seal.
        let set = GripperSet::default();
        let o = instance(
            "shipping_box",
            upright(0.0, Vector3::new(0.0, 0.0, 0.1)),
            Vector3::new(0.30, 0.20, 0.20),
            1.0,
        );
        let top = |strip: bool| -> Vec<Vector3<f64>> {
            let mut out = Vec::new();
            for i in -70..=70 {
                for j in -45..=45 {
                    let (x, y) = (f64::from(i) * 0.002, f64::from(j) * 0.002);
                    if !strip || y > 0.012 {
                        out.push(Vector3::new(x, y, 0.2));
                    }
                }
            }
            out
        };
        let seals = |_: &Pose, _: &SuctionSpec| -> Result<(), String> { Ok(()) };
        let cup = |cloud: &[Vector3<f64>]| {
            ungraspable_choice(GripperChoice::Suction, &set, &o, cloud, 0.1, Some(&seals))
        };
        assert_eq!(cup(&top(false)), None);
        let why = cup(&top(true)).expect("the seal is not seen");
        assert!(why.starts_with("its seal is not seen"), "{why}");
        // The planner from the true box agrees: it finds no cup there either.
        let Tool::Suction(s) = Tool::of(GripperKind::Suction, &set) else { panic!("a cup") };
        let p = plan_suction(GripperKind::Suction, &o.world_from_object, &o.size_m, &top(true), s, 0.1);
        assert!(p.grasps.iter().all(|g| g.approach != Approach::SuctionTop), "{:?}", p.grasps);
        // A seal the true surface refuses stays the reason where nothing seals.
        let never = |_: &Pose, _: &SuctionSpec| -> Result<(), String> { Err("a seam".into()) };
        let why = ungraspable_choice(GripperChoice::Suction, &set, &o, &top(true), 0.1, Some(&never));
        assert!(why.unwrap().starts_with("no seal on its true surface: a seam"));
    }

    #[test]
    fn the_cup_is_planned_only_where_the_observed_surface_would_seal() {
        let s = SuctionSpec::default();
        let size = Vector3::new(0.30, 0.20, 0.30);
        let pose = upright(0.0, Vector3::new(0.0, 0.0, 0.1));
        // Observed points on the top face (z = 0.2), a 2 mm grid, optionally with a hole of 1.2 cm
        // radius at the centre whose floor lies 3 cm down (an opening inside the lip), or bent into a
        // cylinder of 2.5 cm radius (a can lying on its side).
        let top = |hole: bool, bend: bool| -> Vec<Vector3<f64>> {
            let mut out = Vec::new();
            for i in -40..=40 {
                for j in -40..=40 {
                    let (x, y) = (f64::from(i) * 0.002, f64::from(j) * 0.002);
                    let z =
                        if bend { 0.2 - (0.025 - (0.025f64.powi(2) - x * x).max(0.0).sqrt()) } else { 0.2 };
                    let z = if hole && x.hypot(y) < 0.012 { 0.17 } else { z };
                    out.push(Vector3::new(x, y, z));
                }
            }
            out
        };
        let flat = plan_suction(GripperKind::Suction, &pose, &size, &top(false, false), &s, 0.1);
        let best = flat.grasps.first().expect("a flat top seals");
        assert_eq!(best.approach, Approach::SuctionTop);
        assert!((best.world_from_tcp.translation_m.z - 0.2).abs() < 1e-6, "the cup goes to the surface");
        let open = plan_suction(GripperKind::Suction, &pose, &size, &top(true, false), &s, 0.1);
        assert!(open.grasps.iter().all(|g| g.approach != Approach::SuctionTop));
        assert!(open.rejected.iter().any(|r| r.contains("hole or opening")), "{:?}", open.rejected);
        let bent = plan_suction(GripperKind::Suction, &pose, &size, &top(false, true), &s, 0.1);
        assert!(bent.rejected.iter().any(|r| r.contains("not closed")), "{:?}", bent.rejected);
    }

    #[test]
    fn a_cup_goes_straight_down_where_no_face_is_turned_up_and_the_bellows_only_from_above() {
        // A 12 cm cube turned 45° about world x: two faces lean 45° either way, none is up.
        let turned = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_4);
        let pose = Pose::new(turned, Vector3::new(0.0, 0.0, 0.3));
        let size = Vector3::new(0.12, 0.12, 0.12);
        for kind in [GripperKind::Suction, GripperKind::Bellows] {
            let set = GripperSet::default();
            let Tool::Suction(cup) = Tool::of(kind, &set) else { panic!("{kind} is a cup") };
            let p = plan_suction(kind, &pose, &size, &[], cup, 0.1);
            let down = p.grasps.iter().find(|g| g.approach == Approach::SuctionTop).expect("straight down");
            assert_eq!(down.gripper, kind);
            // On the box's top edge (0.3 + 6 √2 cm), the axis down.
            assert!((down.world_from_tcp.translation_m.z - (0.3 + 0.06 * 2f64.sqrt())).abs() < 1e-9);
            assert!((down.world_from_tcp.rotation * Vector3::z() + Vector3::z()).norm() < 1e-9);
            let sides = p.grasps.iter().filter(|g| g.approach == Approach::SuctionSide).count();
            // The flat cup also takes the two faces that stand sideways (±x) and, along their
            // normals, the two that lean 45°; the bellows does neither.
            assert_eq!(sides, if kind == GripperKind::Suction { 2 } else { 0 }, "{kind}");
            let leaning: Vec<&Grasp> = p
                .grasps
                .iter()
                .filter(|g| {
                    (g.world_from_tcp.rotation * Vector3::z()).z > -0.99 && g.approach == Approach::SuctionTop
                })
                .collect();
            assert_eq!(leaning.len(), if kind == GripperKind::Suction { 2 } else { 0 }, "{kind}");
            for g in leaning {
                let axis = g.world_from_tcp.rotation * Vector3::z();
                assert!((axis.z + std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9, "along the normal: {axis}");
            }
        }
        // A face within 30° of up: no straight-down placement besides it.
        let pose =
            Pose::new(Rotation3::from_axis_angle(&Vector3::x_axis(), 0.3), Vector3::new(0.0, 0.0, 0.3));
        let p = plan_suction(GripperKind::Bellows, &pose, &size, &[], &SuctionSpec::bellows(), 0.1);
        assert_eq!(p.grasps.len(), 1);
        assert!((p.grasps[0].world_from_tcp.rotation * Vector3::z()).z < -0.9);
    }

    #[test]
    fn the_bellows_cup_is_planned_on_a_lying_can_the_flat_cups_would_not_seal() {
        // Observed points on a can of 4 cm radius lying along world y, its top at z = 0.2, a 2 mm
        // grid: curved out of plane under a 40 mm lip, and narrower than the pad's 80 mm.
        let radius = 0.04;
        let mut cloud = Vec::new();
        for i in -19..=19 {
            for j in -40..=40 {
                let (x, y) = (f64::from(i) * 0.002, f64::from(j) * 0.002);
                cloud.push(Vector3::new(x, y, 0.2 - radius + (radius * radius - x * x).sqrt()));
            }
        }
        let pose = Pose::new(Rotation3::identity(), Vector3::new(0.0, 0.0, 0.2 - radius));
        let size = Vector3::new(2.0 * radius, 0.16, 2.0 * radius);
        let set = GripperSet::default();
        let bellows = plan_suction(GripperKind::Bellows, &pose, &size, &cloud, &set.bellows, 0.1);
        assert!(!bellows.grasps.is_empty(), "{:?}", bellows.rejected);
        let pad = plan_suction(GripperKind::Pad, &pose, &size, &cloud, &set.pad, 0.1);
        assert!(pad.grasps.is_empty(), "{:?}", pad.grasps);
        assert!(
            pad.rejected.iter().any(|r| r.contains("cm wide") || r.contains("not closed")),
            "{:?}",
            pad.rejected
        );
    }
}

//! Exact 3D IoU of two oriented boxes (cutoop `iou.compute_3d_bbox_iou`, spec §3.4).
//!
//! The reference clips faces (Sutherland–Hodgman) and takes the volume of the convex hull of the
//! clipped points with Qhull. Any exact convex-polytope intersection gives the same number; here box B
//! is expressed in box A's frame and clipped, as a closed polyhedron, by A's six half-spaces. Each cut
//! keeps the clipped faces and adds the cap polygon on the cutting plane; the volume follows from the
//! divergence theorem. Everything lives in fixed-size arrays, so one IoU allocates nothing.
//! Degenerate (flat, touching or empty) intersections have volume 0, as the reference returns 0 when
//! Qhull fails on them.

use nalgebra::{Matrix3, Vector3};
use posebench_core::OrientedBox;

/// Most vertices one face can have (a box face cut by six planes has at most 10).
const MAX_FACE_VERTICES: usize = 14;
/// Most faces the clipped polyhedron can have (6 of B plus 6 caps).
const MAX_FACES: usize = 12;

#[derive(Clone, Copy)]
struct Face {
    v: [Vector3<f64>; MAX_FACE_VERTICES],
    n: usize,
    /// Outward unit normal.
    normal: Vector3<f64>,
}

impl Face {
    const EMPTY: Face = Face {
        v: [Vector3::new(0.0, 0.0, 0.0); MAX_FACE_VERTICES],
        n: 0,
        normal: Vector3::new(0.0, 0.0, 0.0),
    };

    fn empty(normal: Vector3<f64>) -> Self {
        Face { v: [Vector3::zeros(); MAX_FACE_VERTICES], n: 0, normal }
    }

    fn push(&mut self, p: Vector3<f64>) -> bool {
        if self.n == MAX_FACE_VERTICES {
            return false;
        }
        self.v[self.n] = p;
        self.n += 1;
        true
    }

    fn vertices(&self) -> &[Vector3<f64>] {
        &self.v[..self.n]
    }

    /// Polygon area (vertices ordered, convex).
    fn area(&self) -> f64 {
        let v = self.vertices();
        let mut sum = Vector3::zeros();
        for i in 1..v.len().saturating_sub(1) {
            sum += (v[i] - v[0]).cross(&(v[i + 1] - v[0]));
        }
        0.5 * sum.norm()
    }
}

#[derive(Clone, Copy)]
struct Polyhedron {
    faces: [Face; MAX_FACES],
    n: usize,
}

impl Polyhedron {
    const EMPTY: Polyhedron = Polyhedron { faces: [Face::EMPTY; MAX_FACES], n: 0 };

    fn faces(&self) -> &[Face] {
        &self.faces[..self.n]
    }

    fn volume(&self) -> f64 {
        let faces = self.faces();
        let mut reference = Vector3::zeros();
        let mut count = 0.0;
        for f in faces {
            for p in f.vertices() {
                reference += p;
                count += 1.0;
            }
        }
        if count == 0.0 {
            return 0.0;
        }
        reference /= count;
        let volume: f64 =
            faces.iter().filter(|f| f.n >= 3).map(|f| f.area() * f.normal.dot(&(f.v[0] - reference))).sum();
        (volume / 3.0).max(0.0)
    }
}

/// What a cut by one plane did.
enum Cut {
    /// The polyhedron lies inside the half-space.
    Unchanged,
    /// Nothing (or only a flat contact) is left.
    Empty,
    /// The clipped polyhedron was written to the output buffer.
    Clipped,
}

/// Most candidate cap points: two per clipped face.
const MAX_CAP_POINTS: usize = 2 * MAX_FACES + 4;

/// Clips `poly` by the half-space `normal·x ≤ offset` (`normal` unit length) into `out`, whose
/// previous contents are overwritten (its vertex arrays are reused, not re-initialised).
fn clip(poly: &Polyhedron, out: &mut Polyhedron, normal: Vector3<f64>, offset: f64, eps: f64) -> Cut {
    let dist = |p: &Vector3<f64>| normal.dot(p) - offset;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for f in poly.faces() {
        for p in f.vertices() {
            let d = dist(p);
            lo = lo.min(d);
            hi = hi.max(d);
        }
    }
    if hi <= eps {
        return Cut::Unchanged;
    }
    if lo >= -eps {
        return Cut::Empty; // at most a flat contact
    }
    out.n = 0;
    let mut cap = [Vector3::zeros(); MAX_CAP_POINTS];
    let mut n_cap = 0usize;
    let mut add_cap = |p: Vector3<f64>| {
        if n_cap < MAX_CAP_POINTS {
            cap[n_cap] = p;
            n_cap += 1;
        }
    };
    for f in poly.faces() {
        let v = f.vertices();
        if out.n == MAX_FACES {
            break;
        }
        let mut ds = [0.0; MAX_FACE_VERTICES];
        let mut on_plane = true;
        for (d, p) in ds.iter_mut().zip(v) {
            *d = dist(p);
            on_plane &= d.abs() <= eps;
        }
        if on_plane {
            continue; // lies in the cutting plane: the cap replaces it
        }
        let g = &mut out.faces[out.n];
        g.n = 0;
        g.normal = f.normal;
        for i in 0..v.len() {
            let j = if i + 1 == v.len() { 0 } else { i + 1 };
            let (dp, dq) = (ds[i], ds[j]);
            if dp <= eps {
                g.push(v[i]);
                if dp.abs() <= eps {
                    add_cap(v[i]);
                }
            }
            // A proper crossing: one end strictly inside, the other strictly outside.
            if (dp < -eps && dq > eps) || (dp > eps && dq < -eps) {
                let x = v[i] + (v[j] - v[i]) * (dp / (dp - dq));
                g.push(x);
                add_cap(x);
            }
        }
        if g.n >= 3 {
            out.n += 1;
        }
    }
    if out.n < MAX_FACES && cap_polygon(&cap[..n_cap], normal, eps, &mut out.faces[out.n]) {
        out.n += 1;
    }
    Cut::Clipped
}

/// Orders the points of a planar convex cap by angle around their centroid, dropping repeats, into
/// `face`. False when fewer than three distinct points remain.
fn cap_polygon(points: &[Vector3<f64>], normal: Vector3<f64>, eps: f64, face: &mut Face) -> bool {
    let mut unique = [Vector3::zeros(); MAX_CAP_POINTS];
    let mut n = 0;
    let eps2 = eps * eps;
    for p in points {
        if unique[..n].iter().all(|u| (u - p).norm_squared() > eps2) {
            unique[n] = *p;
            n += 1;
        }
    }
    if !(3..=MAX_FACE_VERTICES).contains(&n) {
        return false;
    }
    let centroid = unique[..n].iter().sum::<Vector3<f64>>() / n as f64;
    let helper = if normal.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u = normal.cross(&helper).normalize();
    let w = normal.cross(&u);
    let mut keyed = [(0.0f64, 0usize); MAX_FACE_VERTICES];
    for (k, p) in unique[..n].iter().enumerate() {
        let d = p - centroid;
        keyed[k] = (d.dot(&w).atan2(d.dot(&u)), k);
    }
    keyed[..n].sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    face.n = 0;
    face.normal = normal;
    for &(_, k) in &keyed[..n] {
        face.push(unique[k]);
    }
    true
}

/// The closed polyhedron of a box with half extents `h`, posed by `rotation`, `center` in the frame
/// the clipping happens in.
fn box_polyhedron(rotation: &Matrix3<f64>, center: &Vector3<f64>, h: &Vector3<f64>) -> Polyhedron {
    let corner = |sx: f64, sy: f64, sz: f64| center + rotation * Vector3::new(sx * h.x, sy * h.y, sz * h.z);
    let mut poly = Polyhedron::EMPTY;
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            // Two in-face axes and the four corners around the face, in cyclic order.
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            let mut face = Face::empty(rotation.column(axis) * sign);
            for (sa, sb) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
                let mut s = [0.0; 3];
                s[axis] = sign;
                s[a] = sa;
                s[b] = sb;
                face.push(corner(s[0], s[1], s[2]));
            }
            poly.faces[poly.n] = face;
            poly.n += 1;
        }
    }
    poly
}

/// Volume of the intersection of two oriented boxes, in cubic metres.
pub fn intersection_volume_m3(a: &OrientedBox, b: &OrientedBox) -> f64 {
    let ra = a.pose.rotation.matrix();
    let rb = b.pose.rotation.matrix();
    // B in A's frame: a_from_b = a_from_camera · camera_from_b.
    let rot = ra.transpose() * rb;
    let center = ra.transpose() * (b.pose.translation_m - a.pose.translation_m);
    let half_a = a.size_m / 2.0;
    let scale = a.size_m.max().max(b.size_m.max());
    let eps = 1e-12 * scale;
    // Cheap rejection: the bounding spheres do not meet.
    if center.norm() > (a.size_m.norm() + b.size_m.norm()) / 2.0 {
        return 0.0;
    }
    // Two buffers, swapped after each cut.
    let mut bufs = [box_polyhedron(&rot, &center, &(b.size_m / 2.0)), Polyhedron::EMPTY];
    let mut cur = 0;
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            let mut normal = Vector3::zeros();
            normal[axis] = sign;
            let [b0, b1] = &mut bufs;
            let (src, dst) = if cur == 0 { (&*b0, b1) } else { (&*b1, b0) };
            match clip(src, dst, normal, half_a[axis], eps) {
                Cut::Unchanged => {}
                Cut::Empty => return 0.0,
                Cut::Clipped => cur = 1 - cur,
            }
        }
    }
    bufs[cur].volume()
}

/// Exact IoU of two oriented boxes: `V∩ / (V_A + V_B − V∩)`. Use the symmetry-calibrated predicted
/// rotation for box B to get the benchmark's IoU ([`crate::criteria::instance_errors`] does).
pub fn box_iou(a: &OrientedBox, b: &OrientedBox) -> f64 {
    let inter = intersection_volume_m3(a, b);
    if inter <= 0.0 {
        return 0.0;
    }
    let union = a.volume_m3() + b.volume_m3() - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;
    use posebench_core::Pose;

    fn cube(side: f64, t: Vector3<f64>, r: Rotation3<f64>) -> OrientedBox {
        OrientedBox { pose: Pose::new(r, t), size_m: Vector3::repeat(side) }
    }

    #[test]
    fn analytic_cases_of_the_spec() {
        let id = Rotation3::identity();
        let a = cube(0.1, Vector3::new(0.0, 0.0, 1.0), id);
        assert!((box_iou(&a, &a) - 1.0).abs() < 1e-12);
        let shifted = cube(0.1, Vector3::new(0.04, 0.0, 1.0), id);
        assert!((box_iou(&a, &shifted) - 3.0 / 7.0).abs() < 1e-12);
        let turned = cube(
            0.1,
            Vector3::new(0.0, 0.0, 1.0),
            Rotation3::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_4),
        );
        // Square turned 45° inside itself: overlap is the regular octagon, area 2(√2−1)·s².
        let expected = 2.0 * (2f64.sqrt() - 1.0);
        let expected_iou = expected / (2.0 - expected);
        assert!((box_iou(&a, &turned) - expected_iou).abs() < 1e-12, "{}", box_iou(&a, &turned));
        let half = cube(0.05, Vector3::new(0.0, 0.0, 1.0), id);
        assert!((box_iou(&a, &half) - 0.125).abs() < 1e-12);
    }

    #[test]
    fn touching_and_disjoint_boxes_give_zero() {
        let id = Rotation3::identity();
        let a = cube(0.1, Vector3::zeros(), id);
        assert_eq!(box_iou(&a, &cube(0.1, Vector3::new(0.1, 0.0, 0.0), id)), 0.0);
        assert_eq!(box_iou(&a, &cube(0.1, Vector3::new(0.5, 0.2, 0.0), id)), 0.0);
    }
}

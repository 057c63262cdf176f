//! Mesh builders for the procedural catalog: lathe (revolved profiles), boxes, extrusions, torus
//! arcs for handles and swept tubes, composed without booleans. Every builder also yields the convex
//! pieces its collider is made of, so concave objects (mug, bowl, tote) get an exact decomposition by
//! construction instead of a costly VHACD run.
//!
//! Object frame: y up. Lathe profiles are `(radius, y)` pairs from bottom to top.

use posebench_core::TriMesh;
use std::f32::consts::TAU;

/// A render mesh and the convex point sets of its collider.
#[derive(Clone, Debug, Default)]
pub struct Shape {
    /// Render mesh.
    pub mesh: TriMesh,
    /// Convex pieces (each the hull of its points), object frame.
    pub parts: Vec<Vec<[f32; 3]>>,
}

impl Shape {
    /// Adds another shape.
    pub fn add(&mut self, other: Shape) {
        self.mesh.append(&other.mesh);
        self.parts.extend(other.parts);
    }

    /// Moves everything by `offset`.
    pub fn translate(mut self, offset: [f32; 3]) -> Self {
        self.mesh.translate(offset);
        for part in &mut self.parts {
            for p in part.iter_mut() {
                for k in 0..3 {
                    p[k] += offset[k];
                }
            }
        }
        self
    }

    /// Applies `f` to every point (mesh and parts), e.g. a rotation; normals are recomputed.
    pub fn map(mut self, f: impl Fn([f32; 3]) -> [f32; 3]) -> Self {
        for p in &mut self.mesh.positions_m {
            *p = f(*p);
        }
        for part in &mut self.parts {
            for p in part.iter_mut() {
                *p = f(*p);
            }
        }
        self.mesh.compute_normals();
        self
    }

    /// Scales each axis.
    pub fn scale(self, s: [f32; 3]) -> Self {
        self.map(|p| [p[0] * s[0], p[1] * s[1], p[2] * s[2]])
    }

    /// Re-centres on the render mesh's bounding box (the object-frame convention).
    pub fn centered(self) -> Self {
        let Some((lo, hi)) = self.mesh.bounds() else { return self };
        self.translate([-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -(lo[2] + hi[2]) / 2.0])
    }
}

/// Revolves a profile about y. `solid`: the collider is the hull of the whole surface (use for
/// convex profiles); otherwise no collider parts are produced (the caller supplies them).
pub fn lathe(profile: &[(f32, f32)], segments: usize, solid: bool) -> Shape {
    let mut mesh = TriMesh::default();
    let rings = profile.len();
    for &(r, y) in profile {
        for s in 0..segments {
            let a = TAU * s as f32 / segments as f32;
            mesh.positions_m.push([r * a.cos(), y, -r * a.sin()]);
        }
    }
    let idx = |ring: usize, s: usize| (ring * segments + s % segments) as u32;
    for ring in 0..rings.saturating_sub(1) {
        for s in 0..segments {
            let (a, b, c, d) = (idx(ring, s), idx(ring, s + 1), idx(ring + 1, s + 1), idx(ring + 1, s));
            mesh.triangles.push([a, b, c]);
            mesh.triangles.push([a, c, d]);
        }
    }
    // Close the ends with fans.
    for (ring, y, down) in [(0usize, profile[0].1, true), (rings - 1, profile[rings - 1].1, false)] {
        if profile[ring].0 > 1e-6 {
            let center = mesh.positions_m.len() as u32;
            mesh.positions_m.push([0.0, y, 0.0]);
            for s in 0..segments {
                let (a, b) = (idx(ring, s), idx(ring, s + 1));
                mesh.triangles.push(if down { [center, b, a] } else { [center, a, b] });
            }
        }
    }
    mesh.compute_normals();
    let parts = if solid { vec![mesh.positions_m.clone()] } else { Vec::new() };
    Shape { mesh, parts }
}

/// A thin-walled open container revolved about y: outer profile, wall thickness, and a floor. The
/// collider is a floor disc plus `sectors` wall pieces.
pub fn lathe_shell(outer: &[(f32, f32)], wall: f32, floor: f32, segments: usize, sectors: usize) -> Shape {
    // Outer surface up, then inner surface down to the floor top.
    let mut profile: Vec<(f32, f32)> = outer.to_vec();
    let inner: Vec<(f32, f32)> = outer
        .iter()
        .rev()
        .filter(|&&(_, y)| y >= outer[0].1 + floor)
        .map(|&(r, y)| ((r - wall).max(0.0), y))
        .collect();
    profile.extend(inner);
    let floor_y = outer[0].1 + floor;
    profile.push((0.0, floor_y));
    let mut shape = lathe(&profile, segments, false);
    // Collider: the floor, and wall sectors (each the hull of a band of outer and inner points).
    let r0 = outer[0].0;
    let mut floor_pts = Vec::new();
    for s in 0..16 {
        let a = TAU * s as f32 / 16.0;
        for y in [outer[0].1, floor_y] {
            floor_pts.push([r0 * a.cos(), y, -r0 * a.sin()]);
        }
    }
    shape.parts.push(floor_pts);
    for k in 0..sectors {
        let a0 = TAU * k as f32 / sectors as f32;
        let a1 = TAU * (k + 1) as f32 / sectors as f32;
        let mut pts = Vec::new();
        for &(r, y) in outer {
            for a in [a0, (a0 + a1) / 2.0, a1] {
                pts.push([r * a.cos(), y, -r * a.sin()]);
                let ri = (r - wall).max(0.0);
                pts.push([ri * a.cos(), y, -ri * a.sin()]);
            }
        }
        shape.parts.push(pts);
    }
    shape
}

/// An axis-aligned box centred at `c` with half extents `h`; its own collider piece.
pub fn cuboid(h: [f32; 3], c: [f32; 3]) -> Shape {
    let mut mesh = TriMesh::default();
    for axis in 0..3 {
        for sign in [1.0f32, -1.0] {
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = mesh.positions_m.len() as u32;
            let corners = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)];
            for (ca, cb) in corners {
                let mut p = [0.0f32; 3];
                p[axis] = c[axis] + sign * h[axis];
                p[a] = c[a] + ca * h[a];
                p[b] = c[b] + cb * h[b];
                mesh.positions_m.push(p);
                let mut n = [0.0f32; 3];
                n[axis] = sign;
                mesh.normals.push(n);
                mesh.uvs.push([(ca + 1.0) / 2.0, (cb + 1.0) / 2.0]);
            }
            if sign > 0.0 {
                mesh.triangles.extend([[base, base + 1, base + 2], [base, base + 2, base + 3]]);
            } else {
                mesh.triangles.extend([[base, base + 2, base + 1], [base, base + 3, base + 2]]);
            }
        }
    }
    let parts = vec![mesh.positions_m.clone()];
    Shape { mesh, parts }
}

/// A convex polygon in the x-y plane extruded along z over `[-depth/2, depth/2]`; its own collider.
pub fn extrude(polygon: &[(f32, f32)], depth: f32) -> Shape {
    let mut mesh = TriMesh::default();
    let n = polygon.len() as u32;
    let hz = depth / 2.0;
    for &z in &[hz, -hz] {
        for &(x, y) in polygon {
            mesh.positions_m.push([x, y, z]);
        }
    }
    for i in 1..n - 1 {
        mesh.triangles.push([0, i, i + 1]);
        mesh.triangles.push([n, n + i + 1, n + i]);
    }
    for i in 0..n {
        let j = (i + 1) % n;
        mesh.triangles.push([i, n + i, n + j]);
        mesh.triangles.push([i, n + j, j]);
    }
    mesh.compute_normals();
    let parts = vec![mesh.positions_m.clone()];
    Shape { mesh, parts }
}

/// A torus arc in the x-y plane (a handle): centre `c`, major radius `big`, tube radius `small`,
/// from angle `a0` to `a1` (radians, from +x towards +y). Collider: `pieces` convex segments.
pub fn torus_arc(c: [f32; 3], big: f32, small: f32, a0: f32, a1: f32, pieces: usize) -> Shape {
    let (seg_u, seg_v) = (24usize, 10usize);
    let mut mesh = TriMesh::default();
    let point = |u: f32, v: f32| {
        let a = a0 + (a1 - a0) * u;
        let ring = big + small * v.cos();
        [c[0] + ring * a.cos(), c[1] + ring * a.sin(), c[2] + small * v.sin()]
    };
    for i in 0..=seg_u {
        for j in 0..seg_v {
            mesh.positions_m.push(point(i as f32 / seg_u as f32, TAU * j as f32 / seg_v as f32));
        }
    }
    let idx = |i: usize, j: usize| (i * seg_v + j % seg_v) as u32;
    for i in 0..seg_u {
        for j in 0..seg_v {
            mesh.triangles.push([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)]);
            mesh.triangles.push([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]);
        }
    }
    mesh.compute_normals();
    let parts = (0..pieces)
        .map(|k| {
            let (u0, u1) = (k as f32 / pieces as f32, (k + 1) as f32 / pieces as f32);
            let mut pts = Vec::new();
            for u in [u0, u1] {
                for j in 0..8 {
                    pts.push(point(u, TAU * j as f32 / 8.0));
                }
            }
            pts
        })
        .collect();
    Shape { mesh, parts }
}

/// A tube of radius `r(t)` swept along a path (t in [0, 1] along it); closed ends. Collider: one
/// convex piece per path segment.
pub fn tube(path: &[[f32; 3]], radius: impl Fn(f32) -> f32, sides: usize) -> Shape {
    let mut mesh = TriMesh::default();
    let n = path.len();
    let mut parts = Vec::new();
    let mut rings: Vec<Vec<[f32; 3]>> = Vec::new();
    for i in 0..n {
        let t = i as f32 / (n - 1) as f32;
        let prev = path[i.saturating_sub(1)];
        let next = path[(i + 1).min(n - 1)];
        let d = norm([next[0] - prev[0], next[1] - prev[1], next[2] - prev[2]]);
        // A frame around the tangent: the tangent lies in the x-y plane for our paths, so z is normal.
        let side = [0.0, 0.0, 1.0];
        let other = cross(d, side);
        let r = radius(t).max(1e-4);
        let ring: Vec<[f32; 3]> = (0..sides)
            .map(|s| {
                let a = TAU * s as f32 / sides as f32;
                let (ca, sa) = (a.cos() * r, a.sin() * r);
                [
                    path[i][0] + side[0] * ca + other[0] * sa,
                    path[i][1] + side[1] * ca + other[1] * sa,
                    path[i][2] + side[2] * ca + other[2] * sa,
                ]
            })
            .collect();
        rings.push(ring);
    }
    for ring in &rings {
        mesh.positions_m.extend_from_slice(ring);
    }
    let idx = |i: usize, s: usize| (i * sides + s % sides) as u32;
    for i in 0..n - 1 {
        for s in 0..sides {
            mesh.triangles.push([idx(i, s), idx(i + 1, s), idx(i + 1, s + 1)]);
            mesh.triangles.push([idx(i, s), idx(i + 1, s + 1), idx(i, s + 1)]);
        }
        let mut piece = rings[i].clone();
        piece.extend_from_slice(&rings[i + 1]);
        parts.push(piece);
    }
    for (i, flip) in [(0usize, true), (n - 1, false)] {
        let c = mesh.positions_m.len() as u32;
        mesh.positions_m.push(path[i]);
        for s in 0..sides {
            let (a, b) = (idx(i, s), idx(i, s + 1));
            mesh.triangles.push(if flip { [c, b, a] } else { [c, a, b] });
        }
    }
    mesh.compute_normals();
    Shape { mesh, parts }
}

fn norm(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-12);
    [v[0] / l, v[1] / l, v[2] / l]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// Rotation of a point by `angle` about y.
pub fn rot_y(p: [f32; 3], angle: f32) -> [f32; 3] {
    let (s, c) = angle.sin_cos();
    [c * p[0] + s * p[2], p[1], -s * p[0] + c * p[2]]
}

/// Rotation of a point by `angle` about x.
pub fn rot_x(p: [f32; 3], angle: f32) -> [f32; 3] {
    let (s, c) = angle.sin_cos();
    [p[0], c * p[1] - s * p[2], s * p[1] + c * p[2]]
}

/// Rotation of a point by `angle` about z.
pub fn rot_z(p: [f32; 3], angle: f32) -> [f32; 3] {
    let (s, c) = angle.sin_cos();
    [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]]
}

/// An open-top box with thin walls (tote).
pub fn open_box(l: f32, h: f32, w: f32, t: f32) -> Shape {
    let mut s = cuboid([l, t, w], [0.0, -h + t, 0.0]);
    for zs in [-1.0f32, 1.0] {
        s.add(cuboid([l, h, t], [0.0, 0.0, zs * (w - t)]));
    }
    for xs in [-1.0f32, 1.0] {
        s.add(cuboid([t, h, w - 2.0 * t], [xs * (l - t), 0.0, 0.0]));
    }
    s
}

//! A static 3D k-d tree for exact nearest- and farthest-neighbour queries (the index behind ADD-S
//! and the model diameter). Built once per model; queries allocate nothing but a small stack.

use nalgebra::Vector3;

const LEAF_SIZE: usize = 8;

#[derive(Clone, Debug)]
struct Node {
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    /// Range into `points` for leaves; children for inner nodes.
    start: usize,
    end: usize,
    children: Option<(usize, usize)>,
}

/// A k-d tree over a fixed point set.
#[derive(Clone, Debug)]
pub struct KdTree {
    points: Vec<Vector3<f64>>,
    nodes: Vec<Node>,
}

impl KdTree {
    /// Builds the tree (the points are copied and reordered internally).
    pub fn new(points: &[Vector3<f64>]) -> Self {
        let mut tree = KdTree { points: points.to_vec(), nodes: Vec::new() };
        if !tree.points.is_empty() {
            tree.build(0, tree.points.len());
        }
        tree
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    fn build(&mut self, start: usize, end: usize) -> usize {
        let slice = &mut self.points[start..end];
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for p in slice.iter() {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let id = self.nodes.len();
        self.nodes.push(Node { lo, hi, start, end, children: None });
        if end - start > LEAF_SIZE {
            let dim = (hi - lo).imax();
            let mid = (end - start) / 2;
            slice.select_nth_unstable_by(mid, |a, b| a[dim].total_cmp(&b[dim]));
            let left = self.build(start, start + mid);
            let right = self.build(start + mid, end);
            self.nodes[id].children = Some((left, right));
        }
        id
    }

    fn min_dist2(node: &Node, q: &Vector3<f64>) -> f64 {
        let mut d2 = 0.0;
        for k in 0..3 {
            let d = (node.lo[k] - q[k]).max(q[k] - node.hi[k]).max(0.0);
            d2 += d * d;
        }
        d2
    }

    fn max_dist2(node: &Node, q: &Vector3<f64>) -> f64 {
        let mut d2 = 0.0;
        for k in 0..3 {
            let d = (q[k] - node.lo[k]).abs().max((node.hi[k] - q[k]).abs());
            d2 += d * d;
        }
        d2
    }

    /// Squared distance from `q` to its nearest point (∞ for an empty tree).
    pub fn nearest_dist2(&self, q: &Vector3<f64>) -> f64 {
        let mut best = f64::INFINITY;
        if self.nodes.is_empty() {
            return best;
        }
        let mut stack = Vec::with_capacity(64);
        stack.push(0usize);
        while let Some(id) = stack.pop() {
            let node = &self.nodes[id];
            if Self::min_dist2(node, q) >= best {
                continue;
            }
            match node.children {
                None => {
                    for p in &self.points[node.start..node.end] {
                        best = best.min((p - q).norm_squared());
                    }
                }
                Some((l, r)) => {
                    // Visit the nearer child first: push it last.
                    let (dl, dr) = (Self::min_dist2(&self.nodes[l], q), Self::min_dist2(&self.nodes[r], q));
                    if dl < dr {
                        stack.extend([r, l]);
                    } else {
                        stack.extend([l, r]);
                    }
                }
            }
        }
        best
    }

    /// Squared distance from `q` to its farthest point, or `floor` if no point is farther than
    /// `floor` (lets a caller prune with the best value it already has).
    pub fn farthest_dist2(&self, q: &Vector3<f64>, floor: f64) -> f64 {
        let mut best = floor;
        if self.nodes.is_empty() {
            return best;
        }
        let mut stack = Vec::with_capacity(64);
        stack.push(0usize);
        while let Some(id) = stack.pop() {
            let node = &self.nodes[id];
            if Self::max_dist2(node, q) <= best {
                continue;
            }
            match node.children {
                None => {
                    for p in &self.points[node.start..node.end] {
                        best = best.max((p - q).norm_squared());
                    }
                }
                Some((l, r)) => stack.extend([l, r]),
            }
        }
        best
    }

    /// The points, in the tree's internal order.
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(n: usize) -> Vec<Vector3<f64>> {
        // A deterministic scatter (no RNG dependency).
        (0..n)
            .map(|i| {
                let t = i as f64;
                Vector3::new((t * 0.618_034).fract(), (t * 0.414_213).fract(), (t * 0.732_05).fract())
            })
            .collect()
    }

    #[test]
    fn nearest_and_farthest_match_brute_force() {
        let pts = cloud(1000);
        let tree = KdTree::new(&pts);
        for q in cloud(50).iter().map(|p| p * 1.7 - Vector3::repeat(0.3)) {
            let brute_near = pts.iter().map(|p| (p - q).norm_squared()).fold(f64::INFINITY, f64::min);
            let brute_far = pts.iter().map(|p| (p - q).norm_squared()).fold(0.0, f64::max);
            assert_eq!(tree.nearest_dist2(&q), brute_near);
            assert_eq!(tree.farthest_dist2(&q, 0.0), brute_far);
        }
    }
}

//! Bounding volume hierarchy: a binned SAH build on the host (Wald 2007), flattened into the
//! GPU layout of [`GpuBvhNode`] (two children per node with both child boxes stored in the
//! parent, so traversal tests both children with one node fetch).

use crate::gpu::layout::{GpuBvhNode, GpuTriangle};
use glam::Vec3;
use std::time::Instant;

/// Number of SAH bins per axis.
const BINS: usize = 16;
/// Leaves hold at most this many triangles unless the depth cap or identical centroids force
/// more.
pub const MAX_LEAF: usize = 8;
/// The tree's depth cap; the GPU traversal stack holds this many entries.
pub const MAX_DEPTH: usize = 48;
/// Relative SAH cost of one node traversal (a triangle test costs 1).
const TRAVERSAL_COST: f32 = 1.0;
/// Subtrees with fewer primitives than this are built without forking rayon tasks.
const PARALLEL_THRESHOLD: usize = 4096;

#[derive(Clone, Copy, Debug)]
struct Aabb {
    lo: Vec3,
    hi: Vec3,
}

impl Aabb {
    const EMPTY: Aabb = Aabb {
        lo: Vec3::splat(f32::INFINITY),
        hi: Vec3::splat(f32::NEG_INFINITY),
    };
    fn grow(&mut self, o: &Aabb) {
        self.lo = self.lo.min(o.lo);
        self.hi = self.hi.max(o.hi);
    }
    fn grow_point(&mut self, p: Vec3) {
        self.lo = self.lo.min(p);
        self.hi = self.hi.max(p);
    }
    fn half_area(&self) -> f32 {
        let d = self.hi - self.lo;
        if d.x < 0.0 {
            0.0
        } else {
            d.x * d.y + d.y * d.z + d.z * d.x
        }
    }
}

#[derive(Clone, Copy)]
struct Prim {
    bounds: Aabb,
    centroid: Vec3,
    id: u32,
}

enum Node {
    Leaf {
        bounds: Aabb,
        start: usize,
        count: usize,
    },
    Inner {
        bounds: Aabb,
        children: Box<[Node; 2]>,
    },
}

impl Node {
    fn bounds(&self) -> Aabb {
        match self {
            Node::Leaf { bounds, .. } | Node::Inner { bounds, .. } => *bounds,
        }
    }
}

/// Statistics of a built BVH.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BvhStats {
    /// GPU nodes (interior nodes; leaves live in their parents' child slots).
    pub nodes: usize,
    /// Leaves.
    pub leaves: usize,
    /// Depth of the deepest leaf (the root is depth 0).
    pub depth: usize,
    /// SAH cost relative to the root's surface area, with a triangle test costing 1 and a node
    /// visit `TRAVERSAL_COST`.
    pub sah_cost: f32,
    /// Wall-clock build time in seconds (including flattening).
    pub build_seconds: f64,
    /// Triangles in the tree.
    pub triangles: usize,
}

/// A flattened BVH ready for upload.
#[derive(Clone, Debug)]
pub struct Bvh {
    /// Nodes; node 0 is the root.
    pub nodes: Vec<GpuBvhNode>,
    /// Triangles in leaf order; each stores its original index.
    pub triangles: Vec<GpuTriangle>,
    /// Build statistics.
    pub stats: BvhStats,
}

impl Bvh {
    /// Builds a BVH over triangles given as vertex positions and index triples. Uses all cores
    /// of the current rayon pool.
    pub fn build(positions: &[Vec3], triangles: &[[u32; 3]]) -> Bvh {
        let start = Instant::now();
        let mut prims: Vec<Prim> = {
            use rayon::prelude::*;
            triangles
                .par_iter()
                .enumerate()
                .map(|(i, t)| {
                    let mut b = Aabb::EMPTY;
                    for &v in t {
                        b.grow_point(positions[v as usize]);
                    }
                    Prim {
                        bounds: b,
                        centroid: (b.lo + b.hi) * 0.5,
                        id: i as u32,
                    }
                })
                .collect()
        };
        let root = if prims.is_empty() {
            Node::Leaf {
                bounds: Aabb::EMPTY,
                start: 0,
                count: 0,
            }
        } else {
            build_node(&mut prims, 0, 0)
        };
        let mut out = Bvh {
            nodes: Vec::new(),
            triangles: prims
                .iter()
                .map(|p| {
                    let [a, b, c] = triangles[p.id as usize].map(|i| positions[i as usize]);
                    GpuTriangle::new(a, b, c, p.id)
                })
                .collect(),
            stats: BvhStats {
                triangles: prims.len(),
                ..Default::default()
            },
        };
        let root_area = root.bounds().half_area().max(f32::MIN_POSITIVE);
        let mut cost = 0.0f64;
        flatten_root(&root, &mut out, root_area, &mut cost);
        out.stats.sah_cost = cost as f32;
        out.stats.nodes = out.nodes.len();
        out.stats.build_seconds = start.elapsed().as_secs_f64();
        out
    }
}

fn centroid_bounds(prims: &[Prim]) -> (Aabb, Aabb) {
    let mut b = Aabb::EMPTY;
    let mut c = Aabb::EMPTY;
    for p in prims {
        b.grow(&p.bounds);
        c.grow_point(p.centroid);
    }
    (b, c)
}

fn build_node(prims: &mut [Prim], offset: usize, depth: usize) -> Node {
    let (bounds, cbounds) = if prims.len() > 64 * 1024 {
        use rayon::prelude::*;
        prims.par_chunks(16 * 1024).map(centroid_bounds).reduce(
            || (Aabb::EMPTY, Aabb::EMPTY),
            |mut a, b| {
                a.0.grow(&b.0);
                a.1.grow(&b.1);
                a
            },
        )
    } else {
        centroid_bounds(prims)
    };
    let n = prims.len();
    let leaf = Node::Leaf {
        bounds,
        start: offset,
        count: n,
    };
    if n <= 1 || depth >= MAX_DEPTH {
        return leaf;
    }
    let extent = cbounds.hi - cbounds.lo;
    // Find the best binned SAH split over all three axes.
    let mut best: Option<(f32, usize, usize)> = None; // (cost, axis, split bin)
    for axis in 0..3 {
        if extent[axis] <= 0.0 {
            continue;
        }
        let scale = BINS as f32 / extent[axis];
        let mut bins = [(Aabb::EMPTY, 0usize); BINS];
        for p in prims.iter() {
            let b = (((p.centroid[axis] - cbounds.lo[axis]) * scale) as usize).min(BINS - 1);
            bins[b].0.grow(&p.bounds);
            bins[b].1 += 1;
        }
        let mut right_area = [0.0f32; BINS];
        let mut right_count = [0usize; BINS];
        let mut acc = Aabb::EMPTY;
        let mut cnt = 0;
        for i in (1..BINS).rev() {
            acc.grow(&bins[i].0);
            cnt += bins[i].1;
            right_area[i] = acc.half_area();
            right_count[i] = cnt;
        }
        let mut acc = Aabb::EMPTY;
        let mut cnt = 0;
        for i in 1..BINS {
            acc.grow(&bins[i - 1].0);
            cnt += bins[i - 1].1;
            if cnt == 0 || right_count[i] == 0 {
                continue;
            }
            let cost = acc.half_area() * cnt as f32 + right_area[i] * right_count[i] as f32;
            if best.is_none_or(|b| cost < b.0) {
                best = Some((cost, axis, i));
            }
        }
    }
    let parent_area = bounds.half_area().max(f32::MIN_POSITIVE);
    let mid = match best {
        Some((cost, axis, split)) => {
            let split_cost = TRAVERSAL_COST + cost / parent_area;
            if n <= MAX_LEAF && split_cost >= n as f32 {
                return leaf;
            }
            let scale = BINS as f32 / extent[axis];
            let lo = cbounds.lo[axis];
            partition(prims, |p| {
                ((((p.centroid[axis] - lo) * scale) as usize).min(BINS - 1)) < split
            })
        }
        None => {
            // All centroids coincide: split by index if the leaf would be too large.
            if n <= MAX_LEAF {
                return leaf;
            }
            n / 2
        }
    };
    let mid = if mid == 0 || mid == n { n / 2 } else { mid };
    let (left, right) = prims.split_at_mut(mid);
    let (l, r) = if n > PARALLEL_THRESHOLD {
        rayon::join(
            || build_node(left, offset, depth + 1),
            || build_node(right, offset + mid, depth + 1),
        )
    } else {
        (
            build_node(left, offset, depth + 1),
            build_node(right, offset + mid, depth + 1),
        )
    };
    Node::Inner {
        bounds,
        children: Box::new([l, r]),
    }
}

fn partition(prims: &mut [Prim], pred: impl Fn(&Prim) -> bool) -> usize {
    let mut i = 0;
    let mut j = prims.len();
    while i < j {
        if pred(&prims[i]) {
            i += 1;
        } else {
            j -= 1;
            prims.swap(i, j);
        }
    }
    i
}

/// A child slot: interior node index, or a leaf range.
fn child_ref(
    node: &Node,
    out: &mut Bvh,
    root_area: f32,
    cost: &mut f64,
    depth: usize,
) -> (u32, u32) {
    match node {
        Node::Leaf {
            start,
            count,
            bounds,
        } => {
            out.stats.leaves += 1;
            out.stats.depth = out.stats.depth.max(depth);
            *cost += f64::from(bounds.half_area() / root_area) * *count as f64;
            (*start as u32, *count as u32)
        }
        Node::Inner { .. } => (flatten(node, out, root_area, cost, depth), 0),
    }
}

fn flatten(node: &Node, out: &mut Bvh, root_area: f32, cost: &mut f64, depth: usize) -> u32 {
    let Node::Inner { bounds, children } = node else {
        unreachable!("flatten is called on interior nodes only")
    };
    let index = out.nodes.len();
    out.nodes.push(GpuBvhNode::zeroed());
    *cost += f64::from(bounds.half_area() / root_area) * f64::from(TRAVERSAL_COST);
    let (l, lc) = child_ref(&children[0], out, root_area, cost, depth + 1);
    let (r, rc) = child_ref(&children[1], out, root_area, cost, depth + 1);
    let (lb, rb) = (children[0].bounds(), children[1].bounds());
    out.nodes[index] = GpuBvhNode::new([lb.lo, lb.hi], [rb.lo, rb.hi], [l, r], [lc, rc]);
    index as u32
}

fn flatten_root(root: &Node, out: &mut Bvh, root_area: f32, cost: &mut f64) {
    match root {
        Node::Inner { .. } => {
            flatten(root, out, root_area, cost, 0);
        }
        Node::Leaf { bounds, count, .. } => {
            // A single leaf: one node whose right child is an empty box that no ray hits.
            out.stats.leaves += 1;
            *cost += f64::from(TRAVERSAL_COST) + *count as f64;
            out.nodes.push(GpuBvhNode::new(
                [bounds.lo, bounds.hi],
                [Aabb::EMPTY.lo, Aabb::EMPTY.hi],
                [0, 0],
                [*count as u32, 0],
            ));
            if *count == 0 {
                out.nodes[0] = GpuBvhNode::new(
                    [Aabb::EMPTY.lo, Aabb::EMPTY.hi],
                    [Aabb::EMPTY.lo, Aabb::EMPTY.hi],
                    [0, 0],
                    [0, 0],
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        let mut t = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let b = p.len() as u32;
                let (x, y) = (i as f32, j as f32);
                p.extend([
                    Vec3::new(x, y, 0.0),
                    Vec3::new(x + 1.0, y, 0.0),
                    Vec3::new(x, y + 1.0, 0.0),
                ]);
                t.push([b, b + 1, b + 2]);
            }
        }
        (p, t)
    }

    /// Every triangle appears in exactly one leaf and every leaf box contains its triangles.
    #[test]
    fn every_triangle_in_exactly_one_leaf_inside_its_box() {
        let (p, t) = grid(40);
        let bvh = Bvh::build(&p, &t);
        let mut seen = vec![0u32; t.len()];
        for tri in &bvh.triangles {
            seen[tri.id() as usize] += 1;
        }
        assert!(seen.iter().all(|&s| s == 1));
        let mut covered = vec![false; bvh.triangles.len()];
        for n in &bvh.nodes {
            for c in 0..2 {
                let (lo, hi) = n.child_bounds(c);
                let (idx, count) = n.child(c);
                if count == 0 {
                    assert!((idx as usize) < bvh.nodes.len());
                    continue;
                }
                for k in idx..idx + count {
                    covered[k as usize] = true;
                    for v in bvh.triangles[k as usize].vertices() {
                        assert!(v.cmpge(lo).all() && v.cmple(hi).all());
                    }
                }
            }
        }
        assert!(covered.iter().all(|&c| c));
        assert!(bvh.stats.depth <= MAX_DEPTH);
        assert!(bvh.stats.sah_cost > 1.0);
    }

    #[test]
    fn single_triangle_and_empty_scenes_build() {
        let (p, t) = grid(1);
        let bvh = Bvh::build(&p, &t);
        assert_eq!(bvh.nodes.len(), 1);
        assert_eq!(bvh.nodes[0].child(0), (0, 1));
        let empty = Bvh::build(&[], &[]);
        assert_eq!(empty.nodes.len(), 1);
        assert_eq!(empty.triangles.len(), 0);
    }

    #[test]
    fn identical_triangles_split_by_count() {
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y];
        let t = vec![[0u32, 1, 2]; 100];
        let bvh = Bvh::build(&p, &t);
        assert_eq!(bvh.triangles.len(), 100);
        assert!(bvh.stats.leaves >= 100 / MAX_LEAF);
    }
}

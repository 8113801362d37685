//! Bounding volume hierarchy: a binned SAH build on the host (Wald 2007) of a binary tree,
//! collapsed into the 4-wide tree of [`GpuWideNode`] that the GPU traverses (all four child
//! boxes stored in the parent, so traversal tests them with one node fetch). The binary tree
//! is kept too, flattened into [`GpuBvhNode`], for the textbook kernel that `veach bench`
//! compares against.

pub mod nodes;

use glam::Vec3;
pub use nodes::{COUNT_SHIFT, GpuBvhNode, GpuTriangle, GpuWideNode, WIDE};
use web_time::Instant;

pub mod quantize;

/// Number of SAH bins per axis.
const BINS: usize = 16;
/// Leaves hold at most this many triangles unless the depth cap or identical centroids force
/// more.
pub const MAX_LEAF: usize = 8;
/// The binary tree's depth cap (the 4-wide tree is no deeper but for the levels that split a
/// capped leaf).
pub const MAX_DEPTH: usize = 48;
/// The most triangles in a leaf of the 4-wide tree: a child reference packs the count into 4
/// bits (`COUNT_SHIFT` in `shaders/shared/scene.wgsl`). Larger binary leaves, which only the
/// depth cap makes, are split into subtrees of such leaves.
pub const MAX_WIDE_LEAF: usize = 15;
/// Entries of the GPU traversal stack (`STACK_SIZE` in `shaders/shared/intersect.wgsl` is
/// this plus the 7 slots that pushes not taken write above the top): a near-first traversal
/// holds at most WIDE - 1 siblings per level of the 4-wide tree, whose depth is at most
/// MAX_DEPTH plus the levels that split a capped leaf into wide leaves, fewer than 16 for any
/// leaf of under 2^32 triangles (15 · 4^16 > 2^32).
pub const STACK_ENTRIES: usize = (WIDE - 1) * (MAX_DEPTH + 16);

/// `STACK_SIZE` of `shaders/shared/intersect.wgsl` for a 4-wide tree whose deepest leaf is at
/// `depth` (the root at 0): WIDE - 1 entries per interior level above it, the depth rounded up
/// to a multiple of 4 so that scenes of similar depth share their pipelines, plus the 7 slots
/// above the top. The shader's default is that of the deepest tree ([`STACK_ENTRIES`] + 7).
///
/// Sized per scene because the stack is a function-scope array, which WGSL zero-initialises
/// for every traversal: on lavapipe that is a masked store per lane and entry, and at the
/// default size it took more time than the traversal of a one-ray-per-invocation stage.
pub fn shader_stack_size(depth: usize) -> u32 {
    let levels = depth.clamp(1, MAX_DEPTH + 16).next_multiple_of(4);
    ((WIDE - 1) * levels + 7) as u32
}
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

impl Prim {
    /// Triangle `i` with vertex indices `t` into `positions`.
    fn of(i: usize, t: &[u32; 3], positions: &[Vec3]) -> Prim {
        let mut bounds = Aabb::EMPTY;
        for &v in t {
            bounds.grow_point(positions[v as usize]);
        }
        Prim {
            bounds,
            centroid: (bounds.lo + bounds.hi) * 0.5,
            id: i as u32,
        }
    }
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
    /// Nodes of the 4-wide tree the GPU traverses (interior nodes; leaves live in their
    /// parents' child slots).
    pub nodes: usize,
    /// Depth of the 4-wide tree's deepest leaf (the root is depth 0).
    pub depth: usize,
    /// Interior nodes of the binary SAH tree.
    pub binary_nodes: usize,
    /// Depth of the binary tree's deepest leaf.
    pub binary_depth: usize,
    /// Leaves of the binary tree.
    pub leaves: usize,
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
    /// The 4-wide tree that the GPU traverses; node 0 is the root.
    pub wide: Vec<GpuWideNode>,
    /// The binary tree it was collapsed from, node 0 the root; empty unless built with
    /// [`Bvh::build_with_binary_tree`].
    pub nodes: Vec<GpuBvhNode>,
    /// Triangles in leaf order; each stores its original index.
    pub triangles: Vec<GpuTriangle>,
    /// Build statistics.
    pub stats: BvhStats,
}

impl Bvh {
    /// The depth of the 4-wide tree's deepest leaf (the root at 0), measured by walking it.
    pub fn wide_depth(&self) -> usize {
        let mut deepest = 0;
        let mut stack = vec![(0u32, 0usize)];
        while let Some((node, depth)) = stack.pop() {
            let Some(n) = self.wide.get(node as usize) else {
                continue;
            };
            for c in 0..WIDE {
                match n.child(c) {
                    (0, 0) => {}
                    (child, 0) => stack.push((child, depth + 1)),
                    _ => deepest = deepest.max(depth + 1),
                }
            }
        }
        deepest
    }

    /// Builds a BVH over triangles given as vertex positions and index triples. Uses all cores
    /// of the current rayon pool. The binary tree's nodes are not kept ([`Bvh::nodes`] is
    /// empty; its statistics are); [`Bvh::build_with_binary_tree`] keeps them.
    pub fn build(positions: &[Vec3], triangles: &[[u32; 3]]) -> Bvh {
        Self::build_impl(positions, triangles, false)
    }

    /// [`Bvh::build`], keeping the binary tree's nodes in [`Bvh::nodes`] too, for the textbook
    /// kernel that `veach bench` measures against (`gpu::ReferenceCaster`).
    pub fn build_with_binary_tree(positions: &[Vec3], triangles: &[[u32; 3]]) -> Bvh {
        Self::build_impl(positions, triangles, true)
    }

    fn build_impl(positions: &[Vec3], triangles: &[[u32; 3]], keep_binary: bool) -> Bvh {
        let start = Instant::now();
        let mut prims: Vec<Prim> = {
            use rayon::prelude::*;
            triangles
                .par_iter()
                .enumerate()
                .map(|(i, t)| Prim::of(i, t, positions))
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
            wide: Vec::new(),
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
        let mut flat = Flattener {
            out: &mut out,
            root_area: root.bounds().half_area().max(f32::MIN_POSITIVE),
            cost: 0.0,
            keep: keep_binary,
        };
        flat.flatten_root(&root);
        let cost = flat.cost;
        out.stats.sah_cost = cost as f32;
        let mut wide = WideBuilder {
            prims: &prims,
            nodes: Vec::new(),
            depth: 0,
        };
        wide.node(Slot::Tree(&root), 0);
        out.stats.nodes = wide.nodes.len();
        out.stats.depth = wide.depth;
        out.wide = wide.nodes;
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

/// The flattening of the binary tree into [`Bvh::nodes`] (only counted in the stats and the
/// SAH cost unless `keep`).
struct Flattener<'a> {
    out: &'a mut Bvh,
    root_area: f32,
    cost: f64,
    keep: bool,
}

impl Flattener<'_> {
    /// A child slot: interior node index, or a leaf range.
    fn child_ref(&mut self, node: &Node, depth: usize) -> (u32, u32) {
        match node {
            Node::Leaf {
                start,
                count,
                bounds,
            } => {
                self.out.stats.leaves += 1;
                self.out.stats.binary_depth = self.out.stats.binary_depth.max(depth);
                self.cost += f64::from(bounds.half_area() / self.root_area) * *count as f64;
                (*start as u32, *count as u32)
            }
            Node::Inner { .. } => (self.flatten(node, depth), 0),
        }
    }

    /// Flattens an interior node.
    fn flatten(&mut self, node: &Node, depth: usize) -> u32 {
        let Node::Inner { bounds, children } = node else {
            unreachable!("flatten is called on interior nodes only")
        };
        let index = self.out.stats.binary_nodes;
        self.out.stats.binary_nodes += 1;
        if self.keep {
            self.out.nodes.push(GpuBvhNode::zeroed());
        }
        self.cost += f64::from(bounds.half_area() / self.root_area) * f64::from(TRAVERSAL_COST);
        let (l, lc) = self.child_ref(&children[0], depth + 1);
        let (r, rc) = self.child_ref(&children[1], depth + 1);
        let (lb, rb) = (children[0].bounds(), children[1].bounds());
        if self.keep {
            self.out.nodes[index] =
                GpuBvhNode::new([lb.lo, lb.hi], [rb.lo, rb.hi], [l, r], [lc, rc]);
        }
        index as u32
    }

    fn flatten_root(&mut self, root: &Node) {
        match root {
            Node::Inner { .. } => {
                self.flatten(root, 0);
            }
            Node::Leaf { bounds, count, .. } => {
                // A single leaf: one node whose right child is an empty box that no ray hits.
                self.out.stats.leaves += 1;
                self.out.stats.binary_nodes = 1;
                self.cost += f64::from(TRAVERSAL_COST) + *count as f64;
                if !self.keep {
                    return;
                }
                self.out.nodes.push(GpuBvhNode::new(
                    [bounds.lo, bounds.hi],
                    [Aabb::EMPTY.lo, Aabb::EMPTY.hi],
                    [0, 0],
                    [*count as u32, 0],
                ));
                if *count == 0 {
                    self.out.nodes[0] = GpuBvhNode::new(
                        [Aabb::EMPTY.lo, Aabb::EMPTY.hi],
                        [Aabb::EMPTY.lo, Aabb::EMPTY.hi],
                        [0, 0],
                        [0, 0],
                    );
                }
            }
        }
    }
}

/// A child of a 4-wide node under construction: a subtree of the binary tree, or a range of
/// leaf-order triangles (the parts of a binary leaf too large for a wide leaf).
#[derive(Clone, Copy)]
enum Slot<'a> {
    Tree(&'a Node),
    Range { start: usize, count: usize },
}

/// Collapses the binary tree into the 4-wide one, depth-first (a node's first interior child
/// follows it, which keeps a descent within few cache lines).
struct WideBuilder<'a> {
    prims: &'a [Prim],
    nodes: Vec<GpuWideNode>,
    depth: usize,
}

impl WideBuilder<'_> {
    fn bounds(&self, slot: Slot) -> Aabb {
        match slot {
            Slot::Tree(n) => n.bounds(),
            Slot::Range { start, count } => {
                let mut b = Aabb::EMPTY;
                for p in &self.prims[start..start + count] {
                    b.grow(&p.bounds);
                }
                b
            }
        }
    }

    /// The leaf (start, count) a slot is, if it is one a wide node can hold.
    fn leaf(slot: Slot) -> Option<(usize, usize)> {
        let (start, count) = match slot {
            Slot::Tree(Node::Leaf { start, count, .. }) => (*start, *count),
            Slot::Range { start, count } => (start, count),
            Slot::Tree(Node::Inner { .. }) => return None,
        };
        (count <= MAX_WIDE_LEAF).then_some((start, count))
    }

    /// Opens an interior slot into its children: a binary node's two, or up to `parts` equal
    /// ranges of an oversized leaf.
    fn open(slot: Slot, parts: usize) -> Vec<Slot> {
        let (start, count) = match slot {
            Slot::Tree(Node::Inner { children, .. }) => {
                return vec![Slot::Tree(&children[0]), Slot::Tree(&children[1])];
            }
            Slot::Tree(Node::Leaf { start, count, .. }) => (*start, *count),
            Slot::Range { start, count } => (start, count),
        };
        let size = count.div_ceil(parts.min(count));
        (start..start + count)
            .step_by(size)
            .map(|s| Slot::Range {
                start: s,
                count: size.min(start + count - s),
            })
            .collect()
    }

    /// Emits the wide node of an interior slot: its children are the slot's binary children,
    /// opened largest box first while fewer than four; returns the node's index.
    fn node(&mut self, slot: Slot, depth: usize) -> u32 {
        let index = self.nodes.len();
        self.nodes.push(GpuWideNode::empty());
        let mut kids = match Self::leaf(slot) {
            // A root that is a leaf (or empty) is a node with that one leaf.
            Some(_) => vec![slot],
            None => Self::open(slot, WIDE),
        };
        while kids.len() < WIDE {
            let open = kids
                .iter()
                .enumerate()
                .filter(|(_, k)| Self::leaf(**k).is_none())
                .max_by(|a, b| {
                    let area = |s: Slot| self.bounds(s).half_area();
                    area(*a.1).total_cmp(&area(*b.1))
                })
                .map(|(i, _)| i);
            let Some(i) = open else { break };
            let opened = Self::open(kids[i], WIDE - kids.len() + 1);
            kids.splice(i..=i, opened);
        }
        for (c, &kid) in kids.iter().enumerate() {
            let b = self.bounds(kid);
            match Self::leaf(kid) {
                Some((_, 0)) => {} // the empty scene's root: an empty slot
                Some((start, count)) => {
                    self.depth = self.depth.max(depth + 1);
                    self.nodes[index].set_child(c, (b.lo, b.hi), start as u32, count as u32);
                }
                None => {
                    let child = self.node(kid, depth + 1);
                    self.nodes[index].set_child(c, (b.lo, b.hi), child, 0);
                }
            }
        }
        index as u32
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
        let bvh = Bvh::build_with_binary_tree(&p, &t);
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

    /// Checks the 4-wide tree under `node`: every slot's box contains its subtree's triangles,
    /// leaves hold 1 to MAX_WIDE_LEAF triangles; returns the leaf ranges and the depth.
    fn wide_leaves(bvh: &Bvh, node: u32, depth: usize, out: &mut Vec<(u32, u32)>) -> usize {
        let n = &bvh.wide[node as usize];
        let mut deepest = depth;
        for c in 0..WIDE {
            let (lo, hi) = n.child_bounds(c);
            let (index, count) = n.child(c);
            if (index, count) == (0, 0) {
                continue;
            }
            let first = out.len();
            if count > 0 {
                assert!(count as usize <= MAX_WIDE_LEAF);
                out.push((index, count));
                deepest = deepest.max(depth + 1);
            } else {
                deepest = deepest.max(wide_leaves(bvh, index, depth + 1, out));
            }
            for &(i, k) in &out[first..] {
                for t in &bvh.triangles[i as usize..(i + k) as usize] {
                    for v in t.vertices() {
                        assert!(v.cmpge(lo).all() && v.cmple(hi).all());
                    }
                }
            }
        }
        deepest
    }

    /// The 4-wide tree holds every triangle in exactly one leaf, inside the boxes of all its
    /// ancestors' slots, and its depth is the one the stats report.
    #[test]
    fn the_wide_tree_covers_every_triangle_once() {
        let (p, t) = grid(40);
        let bvh = Bvh::build(&p, &t);
        let mut leaves = Vec::new();
        let depth = wide_leaves(&bvh, 0, 0, &mut leaves);
        let mut seen = vec![0u32; t.len()];
        for (i, k) in leaves {
            for s in &mut seen[i as usize..(i + k) as usize] {
                *s += 1;
            }
        }
        assert!(seen.iter().all(|&s| s == 1));
        assert_eq!(depth, bvh.stats.depth);
        assert!(bvh.stats.depth < bvh.stats.binary_depth);
        assert!(bvh.stats.nodes < bvh.stats.binary_nodes);
    }

    /// A binary leaf too large for a wide leaf (the depth cap makes them) becomes a subtree of
    /// wide leaves over the same triangles.
    #[test]
    fn an_oversized_leaf_splits_into_wide_leaves() {
        let (p, t) = grid(10);
        let prims: Vec<Prim> = t
            .iter()
            .enumerate()
            .map(|(i, tri)| Prim::of(i, tri, &p))
            .collect();
        let (bounds, _) = centroid_bounds(&prims);
        let leaf = Node::Leaf {
            bounds,
            start: 0,
            count: prims.len(),
        };
        let mut wide = WideBuilder {
            prims: &prims,
            nodes: Vec::new(),
            depth: 0,
        };
        wide.node(Slot::Tree(&leaf), 0);
        let mut covered = vec![0u32; prims.len()];
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            for c in 0..WIDE {
                match wide.nodes[i as usize].child(c) {
                    (0, 0) => {}
                    (child, 0) => stack.push(child),
                    (start, count) => {
                        assert!(count as usize <= MAX_WIDE_LEAF);
                        for k in start..start + count {
                            covered[k as usize] += 1;
                        }
                    }
                }
            }
        }
        assert!(covered.iter().all(|&c| c == 1));
        // 100 triangles: 4 ranges of 25, each split into 4 of at most 7.
        assert_eq!(wide.depth, 2);
    }

    /// The most entries a near-first traversal's stack holds below `node` (at `depth`, with
    /// `held` entries already on it), if the ray entered every child: all but one child of
    /// each node on the way down are pushed. Returns (entries, deepest leaf).
    fn worst_stack(bvh: &Bvh, node: u32, depth: usize, held: usize) -> (usize, usize) {
        let n = &bvh.wide[node as usize];
        let kids: Vec<(u32, u32)> = (0..WIDE)
            .map(|c| n.child(c))
            .filter(|&k| k != (0, 0))
            .collect();
        let held = held + kids.len().saturating_sub(1);
        kids.iter()
            .fold((held, depth + 1), |(e, d), &(index, count)| match count {
                0 => {
                    let (e2, d2) = worst_stack(bvh, index, depth + 1, held);
                    (e.max(e2), d.max(d2))
                }
                _ => (e, d),
            })
    }

    /// The stack size the shaders are specialised with (`shader_stack_size`, from the tree's
    /// depth) holds the worst case of every tree: a ray that enters every child everywhere,
    /// on balanced trees and on the deepest ones the builder makes (triangles at geometrically
    /// shrinking distances, and identical ones that only the depth cap stops).
    #[test]
    fn the_specialised_stack_holds_the_worst_case() {
        let spiral: (Vec<Vec3>, Vec<[u32; 3]>) = {
            let mut p = Vec::new();
            for k in 0..200 {
                let s = 0.8f32.powi(k);
                let c = Vec3::new(s, 0.5 * s * (k as f32 * 2.4).cos(), 0.5 * s);
                p.extend([
                    c,
                    c + Vec3::new(0.1 * s, 0.0, 0.0),
                    c + Vec3::new(0.0, 0.1 * s, 0.0),
                ]);
            }
            let t = (0..200u32).map(|k| [3 * k, 3 * k + 1, 3 * k + 2]).collect();
            (p, t)
        };
        let same = (vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0u32, 1, 2]; 3000]);
        for (name, (p, t)) in [("grid", grid(100)), ("spiral", spiral), ("identical", same)] {
            let bvh = Bvh::build(&p, &t);
            let (entries, depth) = worst_stack(&bvh, 0, 0, 0);
            assert_eq!(depth, bvh.stats.depth, "{name}");
            let size = shader_stack_size(depth) as usize;
            assert!(
                entries + 7 <= size,
                "{name}: {entries} entries, stack {size}"
            );
            assert!(size <= STACK_ENTRIES + 7, "{name}");
            assert_eq!(bvh.wide_depth(), depth, "{name}");
            // The spiral's tree is 28 deep and its worst case fills all 3 entries per level:
            // the bound is tight.
            if name == "spiral" {
                assert!(depth > 20, "{name}: depth {depth}");
                assert_eq!(entries, (WIDE - 1) * depth, "{name}");
            }
        }
    }

    /// The constants that the WGSL traversal repeats match these.
    #[test]
    fn the_shaders_agree_on_the_stack_and_the_packed_refs() {
        let module = |name: &str| {
            crate::shader::MODULES
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, s)| *s)
                .unwrap()
        };
        let stack = format!("const STACK_SIZE: u32 = {}u;", STACK_ENTRIES + 7);
        assert!(module("intersect").contains(&stack), "{stack}");
        let shift = format!("const COUNT_SHIFT: u32 = {}u;", COUNT_SHIFT);
        assert!(module("scene").contains(&shift), "{shift}");
    }

    #[test]
    fn single_triangle_and_empty_scenes_build() {
        let (p, t) = grid(1);
        let bvh = Bvh::build_with_binary_tree(&p, &t);
        assert_eq!(bvh.nodes.len(), 1);
        assert_eq!(bvh.nodes[0].child(0), (0, 1));
        let empty = Bvh::build_with_binary_tree(&[], &[]);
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

//! The BVH's GPU node and triangle layouts (WGSL `BvhNode`, `Triangle` in
//! `shaders/shared/scene.wgsl`), owned by the BVH that builds them; `gpu::layout` re-exports
//! them with the other GPU structs.

use bytemuck::{Pod, Zeroable};
use glam::Vec3;

/// A BVH node with both children's boxes (WGSL `BvhNode` in `shaders/shared/scene.wgsl`).
///
/// `xs`, `ys` and `zs` hold (left min, left max, right min, right max) of one axis; `refs`
/// holds (left, right, left count, right count): a count of 0 means the child is the interior
/// node at that index, otherwise a leaf of `count` triangles starting at that index. Index 0
/// with count 0 is an empty slot (the root, node 0, is nobody's child); traversal skips it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuBvhNode {
    /// X extents of both children.
    pub xs: [f32; 4],
    /// Y extents of both children.
    pub ys: [f32; 4],
    /// Z extents of both children.
    pub zs: [f32; 4],
    /// Child references.
    pub refs: [u32; 4],
}

impl GpuBvhNode {
    /// All zeros.
    pub fn zeroed() -> Self {
        Zeroable::zeroed()
    }

    /// A node from both children's boxes, indices and leaf counts.
    pub fn new(l: [Vec3; 2], r: [Vec3; 2], index: [u32; 2], count: [u32; 2]) -> Self {
        GpuBvhNode {
            xs: [l[0].x, l[1].x, r[0].x, r[1].x],
            ys: [l[0].y, l[1].y, r[0].y, r[1].y],
            zs: [l[0].z, l[1].z, r[0].z, r[1].z],
            refs: [index[0], index[1], count[0], count[1]],
        }
    }

    /// Child `c`'s box (lo, hi).
    pub fn child_bounds(&self, c: usize) -> (Vec3, Vec3) {
        let (a, b) = (2 * c, 2 * c + 1);
        (
            Vec3::new(self.xs[a], self.ys[a], self.zs[a]),
            Vec3::new(self.xs[b], self.ys[b], self.zs[b]),
        )
    }

    /// Child `c`'s (index, count).
    pub fn child(&self, c: usize) -> (u32, u32) {
        (self.refs[c], self.refs[2 + c])
    }
}

/// Children per node of the GPU tree ([`GpuWideNode`]).
pub const WIDE: usize = 4;

/// A node of the 4-wide tree that the GPU traverses, collapsed from the binary SAH tree, in
/// full precision on the host: the boxes of up to four children, one component per child, and
/// each child's reference. Not a byte mirror of a WGSL struct (so not in `gpu::layout::all_layouts`): the
/// GPU reads it compressed, from the texels of `scene_buffers::bvh_texels`, and decodes it into
/// WGSL `WideNode` (`shaders/shared/scene.wgsl`). A count of 0 means the
/// child is the interior node at that index, otherwise a leaf of `count` triangles starting at
/// that index; index 0 with count 0 is an empty slot (the root is nobody's child), and its box
/// is empty.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuWideNode {
    /// Minimum x of each child.
    pub lo_x: [f32; 4],
    /// Maximum x of each child.
    pub hi_x: [f32; 4],
    /// Minimum y of each child.
    pub lo_y: [f32; 4],
    /// Maximum y of each child.
    pub hi_y: [f32; 4],
    /// Minimum z of each child.
    pub lo_z: [f32; 4],
    /// Maximum z of each child.
    pub hi_z: [f32; 4],
    /// Child node index, or first triangle of a leaf.
    pub index: [u32; 4],
    /// Leaf triangle counts (0: interior child).
    pub count: [u32; 4],
}

impl GpuWideNode {
    /// A node of empty slots.
    pub fn empty() -> Self {
        GpuWideNode {
            lo_x: [f32::INFINITY; 4],
            hi_x: [f32::NEG_INFINITY; 4],
            lo_y: [f32::INFINITY; 4],
            hi_y: [f32::NEG_INFINITY; 4],
            lo_z: [f32::INFINITY; 4],
            hi_z: [f32::NEG_INFINITY; 4],
            index: [0; 4],
            count: [0; 4],
        }
    }

    /// Sets child slot `c`: its box (lo, hi), index and leaf count.
    pub fn set_child(&mut self, c: usize, (lo, hi): (Vec3, Vec3), index: u32, count: u32) {
        (self.lo_x[c], self.lo_y[c], self.lo_z[c]) = (lo.x, lo.y, lo.z);
        (self.hi_x[c], self.hi_y[c], self.hi_z[c]) = (hi.x, hi.y, hi.z);
        (self.index[c], self.count[c]) = (index, count);
    }

    /// Child `c`'s box (lo, hi).
    pub fn child_bounds(&self, c: usize) -> (Vec3, Vec3) {
        (
            Vec3::new(self.lo_x[c], self.lo_y[c], self.lo_z[c]),
            Vec3::new(self.hi_x[c], self.hi_y[c], self.hi_z[c]),
        )
    }

    /// Child `c`'s (index, count); (0, 0) for an empty slot.
    pub fn child(&self, c: usize) -> (u32, u32) {
        (self.index[c], self.count[c])
    }
}

/// A triangle's three vertices, in BVH leaf order (WGSL `Triangle`); `v0[3]` holds the
/// triangle's original index as `u32` bits.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuTriangle {
    /// First vertex; `w` = original triangle index (bit pattern).
    pub v0: [f32; 4],
    /// Second vertex.
    pub v1: [f32; 4],
    /// Third vertex.
    pub v2: [f32; 4],
}

impl GpuTriangle {
    /// A triangle with its original index.
    pub fn new(a: Vec3, b: Vec3, c: Vec3, id: u32) -> Self {
        GpuTriangle {
            v0: [a.x, a.y, a.z, f32::from_bits(id)],
            v1: [b.x, b.y, b.z, 0.0],
            v2: [c.x, c.y, c.z, 0.0],
        }
    }
    /// The original triangle index.
    pub fn id(&self) -> u32 {
        self.v0[3].to_bits()
    }
    /// The three vertices.
    pub fn vertices(&self) -> [Vec3; 3] {
        [self.v0, self.v1, self.v2].map(|v| Vec3::new(v[0], v[1], v[2]))
    }
}

/// Where a packed child reference keeps its leaf count (`COUNT_SHIFT` in
/// `shaders/shared/scene.wgsl`); the texel address takes the bits below.
pub const COUNT_SHIFT: u32 = 28;

// Scene data shared by every kernel: the BVH and its triangles (bind group 0).
// Layouts mirror crates/veach/src/gpu/layout.rs; a test checks them against naga's reflection.
#import material

// Both children's boxes: xs/ys/zs = (left lo, left hi, right lo, right hi) per axis;
// refs = (left, right, left count, right count); count 0 = interior node index, else a leaf of
// `count` triangles starting at the index; index 0 with count 0 is an empty slot (the root is
// nobody's child).
struct BvhNode {
    xs: vec4<f32>,
    ys: vec4<f32>,
    zs: vec4<f32>,
    refs: vec4<u32>,
}

// Triangle vertices in leaf order; v0.w holds the original triangle index as u32 bits.
struct Triangle {
    v0: vec4<f32>,
    v1: vec4<f32>,
    v2: vec4<f32>,
}

// origin.w = t_min, direction.w = t_max.
struct Ray {
    origin: vec4<f32>,
    direction: vec4<f32>,
}

// prim = original triangle index or NO_HIT; b1, b2 = barycentric weights of vertices 1, 2.
struct Hit {
    t: f32,
    prim: u32,
    b1: f32,
    b2: f32,
}

const NO_HIT: u32 = 0xffffffffu;

@group(0) @binding(0) var<storage, read> bvh_nodes: array<BvhNode>;
@group(0) @binding(1) var<storage, read> bvh_triangles: array<Triangle>;
// Triangles past the first binding when the scene's triangles exceed one storage binding
// (max_storage_buffer_binding_size): the first binding then holds exactly
// arrayLength(&bvh_triangles) of them, and triangle i ≥ that is bvh_triangles_hi[i − it].
@group(0) @binding(9) var<storage, read> bvh_triangles_hi: array<Triangle>;

// True (a pipeline constant set from the scene) when the triangles span both bindings; false
// compiles the second binding's branch out of the traversal loops.
override SPLIT_TRIANGLES: bool = false;

// True (a pipeline constant set from the scene: SceneBuffers::inline_leaves) for small scenes,
// whose traversals are mostly triangle tests: trace_closest and trace_any then intersect a
// node's leaf children within the node's iteration instead of one triangle per iteration.
override INLINE_LEAVES: bool = false;

// Triangle i in BVH leaf order, from whichever binding holds it.
fn bvh_triangle(i: u32) -> Triangle {
    if !SPLIT_TRIANGLES {
        return bvh_triangles[i];
    }
    let n = arrayLength(&bvh_triangles);
    if i < n {
        return bvh_triangles[i];
    }
    return bvh_triangles_hi[i - n];
}
// Original-order geometry for shading: per triangle (i0, i1, i2, material), per vertex
// position (w unused) and shading normal (w unused).
@group(0) @binding(2) var<storage, read> scene_indices: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read> scene_positions: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> scene_normals: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> materials: array<Material>;

// A hit point reconstructed from its barycentrics: position, unit geometric normal (by the
// counter-clockwise winding), interpolated unit shading normal, material index.
struct SurfacePoint {
    p: vec3<f32>,
    ng: vec3<f32>,
    ns: vec3<f32>,
    material: u32,
}

fn surface_point(h: Hit) -> SurfacePoint {
    let idx = scene_indices[h.prim];
    let p0 = scene_positions[idx.x].xyz;
    let p1 = scene_positions[idx.y].xyz;
    let p2 = scene_positions[idx.z].xyz;
    let b0 = 1.0 - h.b1 - h.b2;
    let p = b0 * p0 + h.b1 * p1 + h.b2 * p2;
    let ng = normalize(cross(p1 - p0, p2 - p0));
    let n = b0 * scene_normals[idx.x].xyz + h.b1 * scene_normals[idx.y].xyz + h.b2 * scene_normals[idx.z].xyz;
    let len = length(n);
    let ns = select(ng, n / len, len > 0.0);
    return SurfacePoint(p, ng, ns, idx.w);
}

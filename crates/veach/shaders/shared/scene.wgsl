// Scene data shared by every kernel (bind group 0): the BVH and its triangles, and what shading
// reads (shading_texels).
// Layouts mirror crates/veach/src/gpu/layout.rs; a test checks them against naga's reflection.
#import material

// A node of the binary tree, which only the textbook kernel of `veach bench`
// (bench_reference_closest.wgsl) reads: xs/ys/zs = (left lo, left hi, right lo, right hi) per
// axis; refs = (left, right, left count, right count) with node and triangle indices.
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

// A node of the 4-wide tree that traversal walks, decoded: the four children's boxes, one
// component per child, and their packed refs (bvh_texels below).
struct WideNode {
    lo_x: vec4<f32>,
    hi_x: vec4<f32>,
    lo_y: vec4<f32>,
    hi_y: vec4<f32>,
    lo_z: vec4<f32>,
    hi_z: vec4<f32>,
    refs: vec4<u32>,
}

// The BVH is one read-only storage texture of 16-byte texels (rgba32uint), read with
// textureLoad: on lavapipe a texel fetch is a vectorised gather, where a storage-buffer load
// of a varying index is a loop over the SIMD lanes with a branch per lane and component; on
// GPUs both go through the same cache. A storage texture rather than a sampled one because
// lavapipe's sampled fetch takes a mip level per lane and loads each lane's level offset and
// row stride (a call and 16 scalar loads per fetch); an image load has no levels. Texel i is at (i mod TEXEL_ROW, i / TEXEL_ROW); a BVH of fewer texels than a row
// has one row of exactly its texels. The 4-wide nodes come first, 4 texels each (one cache
// line: scene_buffers::NODE_TEXELS): the compressed boxes (crates/veach/src/bvh/quantize.rs:
// per axis a grid origin and a power-of-two step, and per child and plane an 8-bit grid
// index) and the packed child refs;
// then the leaf triangles, 3 texels each (v0, v1, v2), and one texel of padding. A packed
// child ref is the texel address of the child node or of the leaf's first triangle, with the
// leaf's triangle count in the bits from COUNT_SHIFT up (0: an interior node); a ref of 0 is
// an empty slot (the root is nobody's child). A traversal step fetches the 4 texels at its
// address whether it is a node or a triangle, so lanes at nodes and lanes at triangles share
// one fetch. Mirrors crates/veach/src/gpu/scene_buffers.rs.
@group(0) @binding(0) var bvh_texels: texture_storage_2d<rgba32uint, read>;

const TEXEL_ROW_SHIFT: u32 = 13u; // scene_buffers::TEXEL_ROW = 8192
const TEXEL_ROW_MASK: u32 = 8191u;
// Texels per triangle: a leaf's triangles follow each other TRIANGLE_TEXELS apart.
const TRIANGLE_TEXELS: u32 = 3u;
const COUNT_SHIFT: u32 = 28u; // scene_buffers::COUNT_SHIFT
const ADDRESS_MASK: u32 = 0x0fffffffu;

// The coordinates of texel i of a texture in rows of TEXEL_ROW (the BVH's, the shading data's,
// cast_rays.wgsl's).
fn texel_coords(i: u32) -> vec2<u32> {
    return vec2<u32>(i & TEXEL_ROW_MASK, i >> TEXEL_ROW_SHIFT);
}

fn bvh_texel(i: u32) -> vec4<u32> {
    return textureLoad(bvh_texels, texel_coords(i));
}

// Four consecutive texels: the BVH's at an address (bvh_fetch: a node, or a triangle and the
// next one's first vertex), or a material's or a light's in the shading texture
// (shading_texels4).
struct Texels4 {
    t0: vec4<u32>,
    t1: vec4<u32>,
    t2: vec4<u32>,
    t3: vec4<u32>,
}

fn bvh_fetch(i: u32) -> Texels4 {
    return Texels4(bvh_texel(i), bvh_texel(i + 1u), bvh_texel(i + 2u), bvh_texel(i + 3u));
}

// The four children's planes of one kind (word w, child c in bits 8c) on the grid of `origin`
// and `step`: origin + q step, the sum rounded once (q step is exact), as bvh::quantize::decode.
fn decode_planes(w: u32, origin: f32, step: f32) -> vec4<f32> {
    let q = (vec4<u32>(w) >> vec4<u32>(0u, 8u, 16u, 24u)) & vec4<u32>(255u);
    return vec4<f32>(origin) + vec4<f32>(q) * step;
}

fn as_node(x: Texels4) -> WideNode {
    let o = bitcast<vec3<f32>>(x.t0.xyz);
    let e = (vec3<u32>(x.t0.w) >> vec3<u32>(0u, 8u, 16u)) & vec3<u32>(255u);
    let step = bitcast<vec3<f32>>(e << vec3<u32>(23u));
    return WideNode(
        decode_planes(x.t1.x, o.x, step.x), decode_planes(x.t1.y, o.x, step.x),
        decode_planes(x.t1.z, o.y, step.y), decode_planes(x.t1.w, o.y, step.y),
        decode_planes(x.t2.x, o.z, step.z), decode_planes(x.t2.y, o.z, step.z),
        x.t3,
    );
}

fn as_triangle(x: Texels4) -> Triangle {
    return Triangle(bitcast<vec4<f32>>(x.t0), bitcast<vec4<f32>>(x.t1), bitcast<vec4<f32>>(x.t2));
}

// What shading reads of the scene, as the texels of a read-only storage texture laid out like
// the BVH's (TEXEL_ROW per row), in sections that start at the texels in shading_info: vertex
// v's position at texel 2v and its shading normal at 2v + 1 (f32 bits, w unused); triangle t's
// original-order (i0, i1, i2, material) at triangles + t; material m's 4 texels (Material) at
// materials + 4m; light l's 4 texels (Light, lights.wgsl) at lights + 4l; then the lights' pick
// CDF and each triangle's light index, 4 per texel. A texture rather than storage buffers
// because on lavapipe a storage-buffer load at an index that differs between lanes is a loop
// over the lanes with a branch per lane, where a texel fetch is a gather; shading makes a
// dozen such loads per hit and bpt four more per connection. Mirrors
// crates/veach/src/gpu/scene_buffers.rs (shading_texels).
struct ShadingInfo {
    triangles: u32,
    materials: u32,
    lights: u32,
    light_cdf: u32,
    triangle_lights: u32,
    // The environment light's index, or NO_LIGHT (lights.wgsl).
    environment: u32,
    // The sections of textures.wgsl (scenes with textures, vertex colours or alpha).
    material_textures: u32,
    texture_slots: u32,
    textures: u32,
    attributes: u32,
    pad0: u32,
    pad1: u32,
}

@group(0) @binding(1) var<uniform> shading_info: ShadingInfo;
@group(0) @binding(2) var shading_texels: texture_storage_2d<rgba32uint, read>;

fn shading_texel(i: u32) -> vec4<u32> {
    return textureLoad(shading_texels, texel_coords(i));
}

// The 4 texels from texel b (a material, a light).
fn shading_texels4(b: u32) -> Texels4 {
    return Texels4(shading_texel(b), shading_texel(b + 1u), shading_texel(b + 2u), shading_texel(b + 3u));
}

// Word i of the section of 4 words per texel that starts at texel `base`.
fn shading_word(base: u32, i: u32) -> u32 {
    let t = shading_texel(base + i / 4u);
    let k = i % 4u;
    return select(select(t.x, t.y, k == 1u), select(t.z, t.w, k == 3u), k >= 2u);
}

// Triangle t's vertex indices and material.
fn scene_triangle(t: u32) -> vec4<u32> {
    return shading_texel(shading_info.triangles + t);
}

// Vertex v's position and shading normal.
fn scene_position(v: u32) -> vec3<f32> {
    return bitcast<vec3<f32>>(shading_texel(2u * v).xyz);
}

fn scene_normal(v: u32) -> vec3<f32> {
    return bitcast<vec3<f32>>(shading_texel(2u * v + 1u).xyz);
}

// Material m.
fn scene_material(m: u32) -> Material {
    let t = shading_texels4(shading_info.materials + 4u * m);
    return Material(bitcast<vec4<f32>>(t.t0), bitcast<vec4<f32>>(t.t1), bitcast<vec4<f32>>(t.t2), bitcast<vec4<f32>>(t.t3));
}

// The positions of triangle t's vertices, in its winding order.
struct TrianglePositions {
    p0: vec3<f32>,
    p1: vec3<f32>,
    p2: vec3<f32>,
}

fn triangle_positions(t: u32) -> TrianglePositions {
    let idx = scene_triangle(t);
    return TrianglePositions(scene_position(idx.x), scene_position(idx.y), scene_position(idx.z));
}

// A hit point reconstructed from its barycentrics: position, unit geometric normal (by the
// counter-clockwise winding), interpolated unit shading normal, and the triangle's shading
// texel (its vertex indices and, in w, its material index).
struct SurfacePoint {
    p: vec3<f32>,
    ng: vec3<f32>,
    ns: vec3<f32>,
    tri: vec4<u32>,
}

fn surface_point(h: Hit) -> SurfacePoint {
    let idx = scene_triangle(h.prim);
    let p0 = scene_position(idx.x);
    let p1 = scene_position(idx.y);
    let p2 = scene_position(idx.z);
    let b0 = 1.0 - h.b1 - h.b2;
    let p = b0 * p0 + h.b1 * p1 + h.b2 * p2;
    let ng = normalize(cross(p1 - p0, p2 - p0));
    let n = b0 * scene_normal(idx.x) + h.b1 * scene_normal(idx.y) + h.b2 * scene_normal(idx.z);
    let len = length(n);
    let ns = select(ng, n / len, len > 0.0);
    return SurfacePoint(p, ng, ns, idx);
}

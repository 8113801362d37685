// Bidirectional path sampling state (bind group 1, bindings 11-12): stored light vertices and
// the recursive MIS quantities of Georgiev et al., "Implementing Vertex Connection and
// Merging" (2012, tech. report) — SmallVCM's dVCM and dVC without the merging terms — which
// make the MIS weight of every (s, t) technique O(1) to evaluate. Names carry the measure:
// pdf_w solid angle, pdf_a area; `rev` is the pdf of sampling in the opposite direction.
// Mirrors GpuLightVertex in crates/veach/src/gpu/layout.rs.
#import path

// Techniques on (Frame.techniques).
// s = 0: a camera subpath hits an emitter.
const TECHNIQUE_EMISSION: u32 = 1u;
// s = 1: next-event estimation (light sampling) from a camera vertex.
const TECHNIQUE_NEE: u32 = 2u;
// t = 1: a light vertex connected to the camera (light tracing, splatted).
const TECHNIQUE_CAMERA: u32 = 4u;
// s ≥ 2, t ≥ 2: a light vertex connected to a camera vertex.
const TECHNIQUE_CONNECT: u32 = 8u;
// Weights: no MIS (each technique alone), else the balance or power heuristic.
const TECHNIQUE_NO_MIS: u32 = 16u;
const TECHNIQUE_BALANCE: u32 = 32u;

struct LightVertex {
    // xyz = position, w = material (u32 bits).
    position: vec4<f32>,
    // xyz = shading normal (geometric side), w = dVCM.
    normal: vec4<f32>,
    // xyz = geometric normal, w = dVC.
    geo_normal: vec4<f32>,
    // xyz = unit direction towards the previous vertex, w = edges from the light (u32 bits).
    wo: vec4<f32>,
    // rgb = light subpath throughput.
    throughput: vec4<f32>,
}

// Light vertices of light subpath slot i are at [i * frame.max_depth, i * frame.max_depth + n).
@group(1) @binding(11) var<storage, read_write> light_vertices: array<LightVertex>;
// Per path slot: (dVCM, dVC, stored light vertex count (u32 bits), light flags (u32 bits)).
@group(1) @binding(12) var<storage, read_write> path_mis: array<vec4<f32>>;

// Light subpath flags (path_mis.w): the light is finite (not directional).
const LIGHT_PATH_FINITE: u32 = 1u;

// The MIS heuristic's transform of a pdf ratio: x² (power heuristic, β = 2) or x (balance).
fn mis(x: f32) -> f32 {
    if (frame.techniques & TECHNIQUE_BALANCE) != 0u {
        return x;
    }
    return x * x;
}

// Weight 1 / (1 + Σ others) with the no-MIS switch: a technique alone has weight 1.
fn mis_weight(others: f32) -> f32 {
    if (frame.techniques & TECHNIQUE_NO_MIS) != 0u {
        return 1.0;
    }
    let w = 1.0 / (1.0 + others);
    return select(w, 0.0, is_non_finite(w));
}

// The shading-normal correction of the adjoint BSDF for importance transport (Veach 1997,
// eq. 5.19): |wo·ns| |wi·ng| / (|wo·ng| |wi·ns|), wo towards the previous vertex of the light
// subpath, wi towards the next.
fn shading_correction(wo: vec3<f32>, wi: vec3<f32>, ns: vec3<f32>, ng: vec3<f32>) -> f32 {
    let den = abs(dot(wo, ng)) * abs(dot(wi, ns));
    return select(abs(dot(wo, ns)) * abs(dot(wi, ng)) / den, 0.0, den <= 1e-12);
}

// MIS quantities after the subpath's ray of unit direction travelled `dist` to a vertex with
// |cos| `cos_hit`: dVCM ·= d² (except on the first edge from an infinite light), both ÷ |cos|.
fn mis_after_hit(q: vec2<f32>, dist: f32, cos_hit: f32, scale_dist: bool) -> vec2<f32> {
    var dvcm = q.x;
    if scale_dist {
        dvcm *= mis(dist * dist);
    }
    let c = mis(max(cos_hit, 1e-12));
    return vec2<f32>(dvcm / c, q.y / c);
}

// MIS quantities after BSDF sampling a direction with |cos| `cos_out`, forward pdf `pdf_w`
// and reverse pdf `rev_pdf_w` (Georgiev 2012, eqs. for dVCM and dVC; for a delta lobe dVCM = 0
// and dVC ·= cos).
fn mis_after_scatter(q: vec2<f32>, cos_out: f32, pdf_w: f32, rev_pdf_w: f32, delta: bool) -> vec2<f32> {
    if delta {
        return vec2<f32>(0.0, q.y * mis(cos_out));
    }
    let dvc = mis(cos_out / pdf_w) * (q.y * mis(rev_pdf_w) + q.x);
    return vec2<f32>(mis(1.0 / pdf_w), dvc);
}

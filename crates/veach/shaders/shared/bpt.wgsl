// Bidirectional path sampling state (bind group 1, bindings 11-12): stored light vertices and
// the recursive MIS quantities of Georgiev et al., "Implementing Vertex Connection and
// Merging" (2012, tech. report) — SmallVCM's dVCM, dVC and dVM — which make the MIS weight of
// every (s, t) technique, and of vertex merging, O(1) to evaluate. A subpath's quantities are
// a vec3 (dVCM, dVC, dVM); dVM is kept in PathState.radiance.w between bounces (path.wgsl)
// and, for stored light vertices, in light_vertex_vm (grid.wgsl). Names carry the measure:
// pdf_w solid angle, pdf_a area; `rev` is the pdf of sampling in the opposite direction.
// Mirrors GpuLightVertex in crates/veach/src/gpu/layout.rs.
#import path
#import math

// Techniques on (Frame.techniques: TECHNIQUE_* flags of the generated `constants` module,
// defined with their meaning in crates/veach/src/integrators/plan.rs): EMISSION (s = 0),
// NEE (s = 1), CAMERA (t = 1, splatted), CONNECT (s ≥ 2, t ≥ 2), NO_MIS (each technique alone),
// BALANCE (the balance heuristic), LIGHT_CAMERA (s = 1, t = 1: an area light's point connected
// to the camera), MERGE (vertex merging: its terms in every weight, merge.wgsl). Where light subpaths store their vertices is Frame.light_store (LIGHT_STORE_*:
// none, per path slot, per slot and counted for the light vertex cache of Davidovič et al.
// 2014, or appended to one shared set, the virtual point lights).

struct LightVertex {
    // xyz = position, w = material (u32 bits); with textures (HAS_TEXTURES) the triangle,
    // and throughput.w its barycentrics (pack2x16unorm), where the material is evaluated.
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

// Light vertices of light subpath slot i are at [i * frame.max_depth, i * frame.max_depth + n)
// (bidirectional), or all in [0, counters[COUNT_VPLS]) (virtual point lights).
@group(1) @binding(11) var<storage, read_write> light_vertices: array<LightVertex>;
// Per path slot: the subpath's MIS quantities and its light subpath's bookkeeping.
struct PathMis {
    // dVCM and dVC after the subpath's last hit or scatter.
    dvcm: f32,
    dvc: f32,
    // Light vertices this slot's light subpath stored (read by the light vertex cache's draws).
    stored: u32,
    // LIGHT_PATH_* flags of the slot's light subpath.
    light_flags: u32,
}

// Stored as one vec4 per slot (the u32 fields as bits), read and written through the functions
// below: on lavapipe a store at a lane-dependent index is a loop over the lanes per stored
// value, so one vec4 is cheaper than a struct of four scalars.
@group(1) @binding(12) var<storage, read_write> path_mis: array<vec4<f32>>;

fn load_path_mis(i: u32) -> PathMis {
    let v = path_mis[i];
    return PathMis(v.x, v.y, bitcast<u32>(v.z), bitcast<u32>(v.w));
}

fn store_path_mis(i: u32, m: PathMis) {
    path_mis[i] = vec4<f32>(m.dvcm, m.dvc, bitcast<f32>(m.stored), bitcast<f32>(m.light_flags));
}

// Only the MIS quantities (dVCM, dVC) of slot i: other invocations may be reading its stored
// light vertex count.
fn store_path_mis_quantities(i: u32, mq: vec2<f32>) {
    path_mis[i].x = mq.x;
    path_mis[i].y = mq.y;
}

// The light vertices slot i's light subpath stored.
fn path_mis_stored(i: u32) -> u32 {
    return bitcast<u32>(path_mis[i].z);
}

// Per-technique images: Frame.technique_depth is the largest path length K recorded (0: off).
// Technique (s, t) of length k = s + t − 1 ≤ K has tag (k − 1)(k + 2)/2 + s.
const NO_TAG: u32 = 0xffffffffu;

fn technique_tag(s: u32, k: u32) -> u32 {
    if !TECHNIQUE_IMAGES || k == 0u || k > frame.technique_depth {
        return NO_TAG;
    }
    return (k - 1u) * (k + 2u) / 2u + s;
}

// Light subpath flags (path_mis.w): the light is finite (not directional).
const LIGHT_PATH_FINITE: u32 = 1u;

// The MIS heuristic's transform of a pdf ratio: x² (power heuristic, β = 2) or x (balance).
fn mis(x: f32) -> f32 {
    if (frame.techniques & TECHNIQUE_BALANCE) != 0u {
        return x;
    }
    return x * x;
}

// A kernel that only path tracing runs (its plan's role constant): camera_side_only() is
// then a constant, and the reverse pdfs that only the light-side techniques' weights read
// (dVC, dVM) are not computed. On lavapipe every branch runs both sides under a lane mask, so
// code that a runtime test skips is still executed; a constant removes it.
override CAMERA_SIDE_ONLY: bool = false;

// Only the camera-side techniques (s = 0, s = 1) are on: path tracing. Their weights then
// drop the terms of the light-side techniques (the weight of a technique is computed from the
// set that is on).
fn camera_side_only() -> bool {
    return CAMERA_SIDE_ONLY || (frame.techniques & (TECHNIQUE_CAMERA | TECHNIQUE_CONNECT)) == 0u;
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

// Vertex merging (TECHNIQUE_MERGE): η_VCM = π r² N, the ratio of a merge's pdf to a
// connection's, with r the pass's merge radius and N the light subpaths merged with (the
// sub-pass's: frame.path_count). vm_factor() = mis(η) enters every connection technique's
// weight, vc_factor() = mis(1/η) the merge weights; both 0 without merging (SmallVCM's
// mMisVmWeightFactor and mMisVcWeightFactor).
fn merge_eta() -> f32 {
    let r = frame.merge_radius;
    return PI * r * r * f32(frame.path_count);
}

fn vm_factor() -> f32 {
    return select(0.0, mis(merge_eta()), (frame.techniques & TECHNIQUE_MERGE) != 0u);
}

fn vc_factor() -> f32 {
    return select(0.0, mis(1.0 / merge_eta()), (frame.techniques & TECHNIQUE_MERGE) != 0u);
}

// MIS quantities after the subpath's ray of unit direction travelled `dist` to a vertex with
// |cos| `cos_hit`: dVCM ·= d² (except on the first edge from an infinite light), all ÷ |cos|.
fn mis_after_hit(q: vec3<f32>, dist: f32, cos_hit: f32, scale_dist: bool) -> vec3<f32> {
    var dvcm = q.x;
    if scale_dist {
        dvcm *= mis(dist * dist);
    }
    let c = mis(max(cos_hit, 1e-12));
    return vec3<f32>(dvcm, q.y, q.z) / c;
}

// MIS quantities after BSDF sampling a direction with |cos| `cos_out`, forward pdf `pdf_w`
// and reverse pdf `rev_pdf_w` (Georgiev 2012, eqs. for dVCM, dVC and dVM; for a delta lobe
// dVCM = 0 and dVC, dVM ·= cos).
fn mis_after_scatter(q: vec3<f32>, cos_out: f32, pdf_w: f32, rev_pdf_w: f32, delta: bool) -> vec3<f32> {
    if delta {
        return vec3<f32>(0.0, q.y * mis(cos_out), q.z * mis(cos_out));
    }
    let g = mis(cos_out / pdf_w);
    let dvc = g * (q.y * mis(rev_pdf_w) + q.x + vm_factor());
    let dvm = g * (q.z * mis(rev_pdf_w) + q.x * vc_factor() + 1.0);
    return vec3<f32>(mis(1.0 / pdf_w), dvc, dvm);
}

// ---- MIS weights of the techniques, one function each (used by the shading kernels and by
// the test that checks that the weights of all techniques of a path sum to 1) ----

// s = 0: a camera subpath (MIS quantities `cam`, after the hit) finds emission at a light
// point whose light-sampling pdf is direct_pdf_a (area) and emission pdf emission_pdf_w.
fn weight_emission(cam: vec2<f32>, direct_pdf_a: f32, emission_pdf_w: f32) -> f32 {
    if camera_side_only() {
        // Path tracing: the only other technique is light sampling, whose pdf ratio to this
        // one is mis(direct_pdf_a) · dVCM.
        return mis_weight(mis(direct_pdf_a) * cam.x);
    }
    return mis_weight(mis(direct_pdf_a) * cam.x + mis(emission_pdf_w) * cam.y);
}

// s = 1: light sampling from a camera vertex. bsdf_pdf_w / bsdf_rev_pdf_w: the camera vertex's
// BSDF pdfs towards the light and back; direct_pdf_w: the light sample's solid-angle pdf
// (pick · d² for point lights); cos_v, cos_l: cosines at the vertex and at the light.
fn weight_nee(cam: vec2<f32>, bsdf_pdf_w: f32, bsdf_rev_pdf_w: f32, direct_pdf_w: f32, emission_pdf_w: f32, cos_v: f32, cos_l: f32, light_delta: bool) -> f32 {
    let w_light = select(mis(bsdf_pdf_w / direct_pdf_w), 0.0, light_delta);
    if camera_side_only() {
        return mis_weight(w_light);
    }
    let w_camera = mis(emission_pdf_w * cos_v / (direct_pdf_w * cos_l)) * (vm_factor() + cam.x + cam.y * mis(bsdf_rev_pdf_w));
    return mis_weight(w_light + w_camera);
}

// t = 1: a light vertex (MIS quantities `light`) connected to the camera, whose pdf of
// generating the vertex is camera_pdf_a (area, per pixel); bsdf_rev_pdf_w: the light
// vertex's BSDF pdf of sampling its incoming direction given the direction to the camera.
fn weight_camera(light: vec2<f32>, camera_pdf_a: f32, bsdf_rev_pdf_w: f32) -> f32 {
    return mis_weight(mis(camera_pdf_a / f32(frame.light_paths)) * (vm_factor() + light.x + light.y * mis(bsdf_rev_pdf_w)));
}

// s ≥ 2, t ≥ 2: a light vertex connected to a camera vertex. cam_to_light_a: the camera
// vertex's BSDF pdf of sampling the light vertex (area); light_to_cam_a the reverse;
// light_rev / cam_rev: each vertex's pdf of sampling its incoming direction given the
// connecting one.
fn weight_connect(light: vec2<f32>, cam: vec2<f32>, cam_to_light_a: f32, light_to_cam_a: f32, light_rev: f32, cam_rev: f32) -> f32 {
    let w_light = mis(cam_to_light_a) * (vm_factor() + light.x + light.y * mis(light_rev));
    let w_camera = mis(light_to_cam_a) * (vm_factor() + cam.x + cam.y * mis(cam_rev));
    return mis_weight(w_light + w_camera);
}

// Vertex merging: a camera vertex (quantities `cam` after the hit) merged with a light vertex
// (`light`, after its hit) at the same point. cam_pdf_w: the camera vertex's BSDF pdf of the
// light vertex's incoming direction, cam_rev_pdf_w the reverse (SmallVCM's MergeAtVertex).
fn weight_merge(light: vec3<f32>, cam: vec3<f32>, cam_pdf_w: f32, cam_rev_pdf_w: f32) -> f32 {
    let w_light = light.x * vc_factor() + light.z * mis(cam_pdf_w);
    let w_camera = cam.x * vc_factor() + cam.z * mis(cam_rev_pdf_w);
    return mis_weight(w_light + w_camera);
}

// The geometry of connecting surface point p to the pinhole (t = 1): the pixel it projects to,
// the unit direction to the camera, the camera's area pdf of p (SmallVCM's image_to_surface,
// with |cos| at p from the shading normal ns), and the shadow ray (offset along the geometric
// normal ng to the camera's side). `valid` is false outside the image or behind the camera.
struct CameraConnection {
    pixel: u32,
    wc: vec3<f32>,
    image_to_surface: f32,
    ray: Ray,
    valid: bool,
}

fn connect_to_camera(p: vec3<f32>, ns: vec3<f32>, ng: vec3<f32>) -> CameraConnection {
    var c: CameraConnection;
    c.valid = false;
    let raster = camera_raster(p);
    if raster.z <= 0.0 {
        return c;
    }
    let to_cam = camera_position() - p;
    let dist2 = dot(to_cam, to_cam);
    c.wc = to_cam / sqrt(dist2);
    let cos_cam = dot(camera_forward(), -c.wc);
    if cos_cam <= 0.0 {
        return c;
    }
    let d_img = image_plane_distance() / cos_cam;
    c.image_to_surface = d_img * d_img / cos_cam * abs(dot(ns, c.wc)) / dist2;
    let o = offset_ray_origin(p, select(-ng, ng, dot(ng, c.wc) > 0.0));
    c.ray = Ray(vec4<f32>(o, 0.0), vec4<f32>(camera_position() - o, 1.0));
    c.pixel = u32(raster.y) * frame.width + u32(raster.x);
    c.valid = true;
    return c;
}

// Wavefront path state (bind group 1): the path slots (state, ray, hit), the extension-ray
// queues (ping-ponged by bounce: the current one is read, the next one appended to), the
// shadow-ray queue, counters and the film. The indirect dispatch arguments are in
// group 2 (queue.wgsl), bound only by the setup kernels: a buffer may not be bound for
// writing in the dispatch that reads it as indirect arguments.
// Mirrors GpuPathState / GpuPathSlot / GpuShadowRay in crates/veach/src/gpu/layout.rs.
#import constants
#import scene
#import frame
#import math
#import rng
#import film

struct PathState {
    // rgb = throughput; w (camera subpaths) = the product of η² over the refractions so far,
    // each of which scaled the throughput by 1/η², for Russian roulette to divide back out
    // (light subpaths: unused).
    throughput: vec4<f32>,
    // rgb = radiance gathered so far.
    radiance: vec4<f32>,
    // The pixel (camera subpaths) or the slot (light subpaths) the path belongs to.
    pixel: u32,
    // Bounces so far.
    bounce: u32,
    // PATH_* flags.
    flags: u32,
    // The random number generator's state.
    rng: u32,
}

// A path slot: its state, its next ray and that ray's closest hit, in one binding (WebGPU's
// default limit is 8 storage buffers per shader stage).
struct PathSlot {
    state: PathState,
    ray: Ray,
    hit: Hit,
}

struct ShadowRay {
    ray: Ray,
    // rgb = unoccluded contribution, w = path slot (u32 bits).
    contribution: vec4<f32>,
    // With per-technique images: x = MIS weight, y = technique tag (u32 bits).
    extra: vec4<f32>,
}

// PathState.flags flags.
// The path stopped at a vertex that the vpl_gather stage connects to the virtual point lights.
const PATH_GATHER: u32 = 2u;
// The last bounce sampled a delta lobe (light subpaths: the vertex is reached through a mirror
// or glass).
const PATH_AFTER_DELTA: u32 = 4u;
// Camera subpaths: the AOVs of the first non-delta vertex have been written.
const PATH_AOV_DONE: u32 = 8u;

// Counters (`GpuCounters` in crates/veach/src/gpu/layout.rs), indexed by COUNT_* of the
// generated `constants` module: the current, next and shadow queue lengths, extension and
// shadow rays traced, NaN/Inf samples discarded, paths ended by Russian roulette, light
// vertices stored in a count (the cache, the virtual point lights), the first virtual point
// light of the vpl_gather chunk (vpl_next_chunk advances it), and traversals (and gather
// loops) that the driver's loop limit cut short (intersect.wgsl). VPL_CHUNK (lights per
// vpl_gather dispatch) is explained where it is defined, in integrators/wavefront.rs.

@group(1) @binding(1) var<storage, read_write> paths: array<PathSlot>;
// The two extension queues, one half each: the current one (read) is half
// frame.queue_parity, the next one (appended to) the other; the host flips the parity
// between bounces, so the queue appended to in one bounce is read in the next.
@group(1) @binding(4) var<storage, read_write> queues: array<u32>;
@group(1) @binding(6) var<storage, read_write> shadow_queue: array<ShadowRay>;
@group(1) @binding(7) var<storage, read_write> counters: array<atomic<u32>, COUNTERS>;
// Film (film.wgsl): per pixel FILM_SUM_WORDS (rgb sums as fixed point, then the sample
// count), and FILM_SQ_WORDS (rgb sums of squares), then, with AOVs on, FILM_AOV_WORDS of AOV
// sums per pixel from word FILM_SQ_WORDS × pixels on (aov_add).
@group(1) @binding(9) var<storage, read_write> film_sum: array<vec4<u32>>;
@group(1) @binding(10) var<storage, read_write> film_sq: array<vec4<u32>>;
// Methods that splat: each pixel's camera-path sample of the pass in progress (rgb, w = 1 if
// it had one), squared with the pass's splats at its end (fold_splats.wgsl).
@group(1) @binding(17) var<storage, read_write> film_pass: array<vec4<f32>>;

// Adds `sums` to `pixel`'s fixed-point sums and, if `squared`, `squares` to its squares (film.wgsl),
// all or nothing: false, and nothing added, if any sum or square would overflow. The caller
// screens the values (finite, 0 ≤ v ≤ FIXED_MAX). One pixel is written by one invocation
// at a time (accumulate: one path per pixel per sub-pass; fold_splats: one per pixel), so
// no atomics.
fn film_add(pixel: u32, sums: vec3<f32>, squares: vec3<f32>, squared: bool) -> bool {
    let s0 = pixel * (FILM_SUM_WORDS / 4u);
    let q0 = pixel * (FILM_SQ_WORDS / 4u);
    let q = min(squares, vec3<f32>(FIXED_MAX));
    let r = fixed_add(film_sum[s0], fixed_from(sums.x));
    let g = fixed_add(film_sum[s0 + 1u], fixed_from(sums.y));
    let b = fixed_add(film_sum[s0 + 2u], fixed_from(sums.z));
    let r2 = fixed_add(film_sq[q0], fixed_from(q.x));
    let g2 = fixed_add(film_sq[q0 + 1u], fixed_from(q.y));
    let b2 = fixed_add(film_sq[q0 + 2u], fixed_from(q.z));
    let ok = !(r.overflow || g.overflow || b.overflow || r2.overflow || g2.overflow || b2.overflow)
        && max(squares.x, max(squares.y, squares.z)) <= FIXED_MAX;
    if ok {
        film_sum[s0] = r.v;
        film_sum[s0 + 1u] = g.v;
        film_sum[s0 + 2u] = b.v;
        if squared {
            film_sq[q0] = r2.v;
            film_sq[q0 + 1u] = g2.v;
            film_sq[q0 + 2u] = b2.v;
        }
    }
    return ok;
}

// Counts one more sample of `pixel`.
fn film_count(pixel: u32) {
    let k = pixel * (FILM_SUM_WORDS / 4u) + 3u;
    film_sum[k] = vec4<u32>(film_sum[k].x + 1u, 0u, 0u, 0u);
}

// Adds the first n components of v to AOV `at` (AOV_*: two words per component, film.wgsl:
// aov_fixed) of `pixel`: one camera path per pixel per sub-pass adds to them, so no atomics.
fn aov_add(pixel: u32, at: u32, v: vec3<f32>, n: u32) {
    let base = (FILM_SQ_WORDS * frame.width * frame.height + pixel * FILM_AOV_WORDS) / 4u;
    for (var c = 0u; c < n; c++) {
        // Component c's limbs: words w and w + 1 of the pixel's AOVs (w even), one vector.
        let w = at + 2u * c;
        let k = base + w / 4u;
        let j = w % 4u;
        let a = aov_fixed(v[c]);
        var e = film_sq[k];
        let lo = e[j] + a.x;
        e[j + 1u] += a.y + select(0u, 1u, lo < a.x);
        e[j] = lo;
        film_sq[k] = e;
    }
}

// The 1D index of an invocation in a 2D indirect grid of 64-wide workgroups.
fn grid_index(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    return gid.y * groups.x * WORKGROUP + gid.x;
}

const NO_ENTRY: u32 = 0xffffffffu;

// The first entry of the current (next: false) or next (next: true) extension queue.
fn queue_base(next: bool) -> u32 {
    let parity = frame.queue_parity & 1u;
    return select(parity, 1u - parity, next) * (arrayLength(&queues) / 2u);
}

// Entry q of the current extension queue: a path slot.
fn queue_cur_at(q: u32) -> u32 {
    return queues[queue_base(false) + q];
}

// The queue entry of this invocation in the queue whose length is counters[count], or
// NO_ENTRY past its end.
fn queue_entry(gid: vec3<u32>, groups: vec3<u32>, count: u32) -> u32 {
    let q = grid_index(gid, groups);
    return select(NO_ENTRY, q, q < atomicLoad(&counters[count]));
}

// Appends path slot `p` to the next extension queue.
fn append_next(p: u32) {
    let n = atomicAdd(&counters[COUNT_NEXT], 1u);
    queues[queue_base(true) + n] = p;
}

// The render's sampler (rng.wgsl): true for sobol, false for independent. A pipeline
// constant of the kernels that draw random numbers, so that each is compiled with one
// sampler's code only (a CPU adapter would run both sides of a branch on it).
override SOBOL: bool = false;

// The random numbers of camera (light = false) or light subpath `id` (its pixel or slot) in
// this pass: path_rng starts them, path_rng_resume goes on from a state saved in
// PathState.rng. The light subpaths' stream is apart from the camera's.
fn path_rng(id: u32, light: bool) -> Rng {
    return rng_start(id, frame.pass_index, path_stream(light), select(0u, 1u, SOBOL));
}

fn path_rng_resume(state: u32, id: u32, light: bool) -> Rng {
    return rng_resume(state, id, frame.pass_index, path_stream(light), select(0u, 1u, SOBOL));
}

// The stream word of camera or light subpaths.
fn path_stream(light: bool) -> u32 {
    return frame.seed ^ select(0u, 0x9e3779b9u, light);
}

// The sobol sampler's dimensions (rng_dimension): a camera subpath draws its pixel jitter from
// dimension 0 and a light subpath its emission from 0 to 2 (the light and the point on it,
// one 2-D draw: pick_light_rescaled; the direction; the side); a vertex after `bounce` bounces
// draws from bounce_dimension on. Camera vertices: + 0 the light and the point on it, + 2
// the BSDF sample's direction, + 3 its lobe, + 4 Russian roulette; light vertices: + 0 the
// direction, + 1 the lobe, + 2 Russian roulette. The light vertex cache's picks
// (rng_next_u32, hashes) draw from dimensions 2^31 + 2^16 · bounce on.
const DIMS_PER_BOUNCE: u32 = 8u;

fn bounce_dimension(bounce: u32, light: bool) -> u32 {
    return select(1u, 4u, light) + bounce * DIMS_PER_BOUNCE;
}

// A ray leaving surface point p (geometric normal ng) in direction w, its origin offset to
// the side w points to.
fn spawn_ray(p: vec3<f32>, ng: vec3<f32>, w: vec3<f32>) -> Ray {
    let n = select(-ng, ng, dot(ng, w) > 0.0);
    return Ray(vec4<f32>(offset_ray_origin(p, n), 0.0), vec4<f32>(w, F32_MAX));
}

// Unbiased Russian roulette from the fourth bounce on: the path survives with probability
// min(max β · η², 0.95) and β is divided by it. Returns false (and counts it) when the path
// ends. `eta2` is PathState.throughput.w: a camera subpath inside glass carries 1/η² = 0.44
// of its throughput (ior 1.5) that it gets back on leaving, which is no reason to end it; with
// the factor divided out (pbrt-v4's etaScale, Mitsuba's η²) caustic paths through glass
// survive as often as those outside it.
fn russian_roulette(beta: ptr<function, vec3<f32>>, rng: ptr<function, Rng>, bounce: u32, eta2: f32) -> bool {
    if bounce < 3u {
        return true;
    }
    let b = *beta;
    let survive = min(max(b.x, max(b.y, b.z)) * eta2, 0.95);
    if rng_next_f32(rng) >= survive {
        atomicAdd(&counters[COUNT_RR], 1u);
        return false;
    }
    *beta = b / survive;
    return true;
}

// True if the shading and geometric normals agree on whether wo and wi are on the same side
// (else the sample would leak light through the surface).
fn sides_agree(ns: vec3<f32>, ng: vec3<f32>, wo: vec3<f32>, wi: vec3<f32>) -> bool {
    return (dot(ns, wo) * dot(ns, wi) > 0.0) == (dot(ng, wo) * dot(ng, wi) > 0.0);
}

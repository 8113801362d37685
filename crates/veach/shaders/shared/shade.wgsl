// What the shading kernels share: the shading point of a hit, the one way a shadow ray is
// queued, and the one way a subpath continues by BSDF sampling (camera_shade and light_shade).
#import bpt
#import bsdf
#import scene
#import textures
#import math

// A hit as shading sees it.
struct ShadingPoint {
    // Position and geometric normal (unit).
    p: vec3<f32>,
    ng: vec3<f32>,
    // Unit shading normal, flipped to the geometric normal's side.
    ns: vec3<f32>,
    // Unit direction back along the ray.
    wo: vec3<f32>,
    // The hit triangle's material, and its index.
    m: Material,
    material: u32,
}

// The shading point of hit `h` of `ray` (whose direction is unit length).
// With textures (HAS_TEXTURES), the material is the one at the hit point: factors times
// textures and vertex colour, the shading normal bent by the normal texture (textures.wgsl).
fn shading_point(h: Hit, ray: Ray) -> ShadingPoint {
    let sp = surface_point(h);
    var m = scene_material(sp.tri.w);
    var n = sp.ns;
#if HAS_TEXTURES
    let tm = textured_material(m, sp.tri, h.b1, h.b2, n);
    m = tm.m;
    n = tm.ns;
#endif
    let ns = select(-n, n, dot(n, sp.ng) >= 0.0);
    return ShadingPoint(sp.p, sp.ng, ns, -ray.direction.xyz, m, sp.tri.w);
}

// Queues a shadow ray whose unoccluded contribution `contrib` goes to `to` (a path slot
// for the `shadow` stage, a pixel for `splat_shadow`); with per-technique images on, also its
// MIS weight `w` and technique tag.
fn enqueue_shadow(ray: Ray, contrib: vec3<f32>, to: u32, w: f32, tag: u32) {
    let s = atomicAdd(&counters[COUNT_SHADOW], 1u);
    shadow_queue[s].ray = ray;
    shadow_queue[s].contribution = vec4<f32>(contrib, bitcast<f32>(to));
    if technique_images_on() {
        // NO_TAG too: splat_shadow reads the tag of every entry when the images are on.
        shadow_queue[s].extra = vec4<f32>(w, bitcast<f32>(tag), 0.0, 0.0);
    }
}

// Queues the shadow ray from surface point from_p (geometric normal ng) to to_p, both ends
// offset off their surfaces (the far end only if `end_offset`: not for a point light).
fn enqueue_shadow_between(from_p: vec3<f32>, ng: vec3<f32>, to_p: vec3<f32>, to_n: vec3<f32>, end_offset: bool, contrib: vec3<f32>, to: u32, w: f32, tag: u32) {
    let ng_out = select(-ng, ng, dot(ng, to_p - from_p) > 0.0);
    let o = offset_ray_origin(from_p, ng_out);
    var end = to_p;
    if end_offset {
        end = offset_ray_origin(to_p, select(-to_n, to_n, dot(to_n, from_p - to_p) > 0.0));
    }
    enqueue_shadow(Ray(vec4<f32>(o, 0.0), vec4<f32>(end - o, 1.0)), contrib, to, w, tag);
}

// Continues the subpath in `slot` at `sp` by the BSDF sample `bs`: the throughput times the
// sample's weight (and, for importance transport, the shading-normal correction), the MIS
// quantities after the scatter, Russian roulette (with `eta2`, PathState.throughput.w, over
// the sample's radiance scale), and the spawned ray queued for the next bounce.
// Returns whether the subpath goes on.
fn scatter(sp: ShadingPoint, bs: BsdfSample, importance: bool, slot: u32, bounce: u32, beta: ptr<function, vec3<f32>>, eta2: ptr<function, f32>, mq: ptr<function, vec3<f32>>, rng: ptr<function, Rng>) -> bool {
    if !(bs.pdf_w > 0.0 && max3(bs.weight) > 0.0 && sides_agree(sp.ns, sp.ng, sp.wo, bs.wi)) {
        return false;
    }
    if importance {
        *beta = *beta * (bs.weight * shading_correction(sp.wo, bs.wi, sp.ns, sp.ng));
    } else {
        *beta = *beta * bs.weight;
        *eta2 = *eta2 / bs.radiance_scale;
    }
    let delta = (bs.flags & BSDF_DELTA) != 0u;
    // The reverse pdf enters dVC and dVM only, which path tracing's weights do not read.
    var rev = bs.pdf_w;
    if !delta && !CAMERA_SIDE_ONLY {
        rev = bsdf_pdf(sp.m, sp.ns, bs.wi, sp.wo);
    }
    *mq = mis_after_scatter(*mq, abs(dot(sp.ns, bs.wi)), bs.pdf_w, rev, delta);
    if !russian_roulette(beta, rng, bounce, *eta2) || !(max3(*beta) > 0.0) {
        return false;
    }
    paths[slot].ray = spawn_ray(sp.p, sp.ng, bs.wi);
    append_next(slot);
    return true;
}

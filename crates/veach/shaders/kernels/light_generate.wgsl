// Starts light subpaths: picks a light by power, samples a point and a direction on it
// (cosine-weighted for area lights, the light's distribution for punctual ones), and
// initialises throughput and the MIS quantities (SmallVCM's GenerateLightSample):
//   throughput = Le |cos| / pdf_emit,  dVCM = mis(pdf_direct_a / pdf_emit),
//   dVC = mis(|cos| / pdf_emit) (0 for delta lights), dVM = dVC · vc_factor() (PathState.radiance.w).
// With TECHNIQUE_LIGHT_CAMERA (light tracing), an area light's point y0 is also connected to
// the camera (s = 1, t = 1), its shadow ray traced here and the result splatted:
//   contribution = Le(y0 → camera) · image_to_surface / (pdf_a(y0) · light_paths).
// Dispatch: one invocation per path slot (frame.path_count), 2D grid of 64-wide workgroups.
// Reads: frame, scene (its lights). Writes: paths (state and ray), path_mis, queues (the next one), film_splat,
// counters (COUNT_NEXT, COUNT_SHADOW_RAYS, COUNT_NAN, COUNT_CUT_SHORT).
#import bpt
#import splat
#import intersect
#import cut_short
#import lights
#import rng
#import math

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = grid_index(gid, groups);
    if i >= frame.path_count {
        return;
    }
    let slot_id = frame.pixel_offset + i;
    var rng = path_rng(slot_id, true);
    paths[i].state = PathState(vec4<f32>(0.0), vec4<f32>(0.0), slot_id, 0u, 0u, rng.state);
    store_path_mis(i, PathMis(0.0, 0.0, 0u, 0u));
    if frame.light_count == 0u {
        return;
    }
    let pick = draw_light(&rng, SOBOL, frame.light_count);
    let li = pick.index;
    let e = sample_emission(li, pick.u, rng_next_2d(&rng), rng_next_f32(&rng));
    if !e.valid || e.emission_pdf_w <= 0.0 {
        paths[i].state.rng = rng.state;
        return;
    }
    if (frame.techniques & TECHNIQUE_LIGHT_CAMERA) != 0u && !e.is_delta && e.is_finite {
        connect_light_to_camera(li, e);
    }
    let beta = e.le * (e.cos_light / e.emission_pdf_w);
    let dvcm = mis(e.direct_pdf_a / e.emission_pdf_w);
    let dvc = select(mis(e.cos_light / e.emission_pdf_w), 0.0, e.is_delta);
    var o = e.origin;
    if !e.is_delta && e.is_finite {
        o = offset_ray_origin(e.origin, e.n);
    }
    paths[i].ray = Ray(vec4<f32>(o, 0.0), vec4<f32>(e.dir, F32_MAX));
    let dvm = dvc * vc_factor();
    paths[i].state = PathState(vec4<f32>(beta, 0.0), vec4<f32>(0.0, 0.0, 0.0, dvm), slot_id, 0u, 0u, rng.state);
    store_path_mis(i, PathMis(dvcm, dvc, 0u, select(0u, LIGHT_PATH_FINITE, e.is_finite)));
    append_next(i);
}

// s = 1, t = 1 for an area light's sampled point.
fn connect_light_to_camera(li: u32, e: EmissionSample) {
    let cc = connect_to_camera(e.origin, e.n, e.n);
    if !cc.valid {
        return;
    }
    // e.le is the emission at the sampled point (with its texture); it reaches the camera
    // if the camera is on the emitting side (either, double-sided).
    let front = dot(e.n, cc.wc) > 0.0 || scene_light(li).emission.w > 0.5;
    let le = select(vec3<f32>(0.0), e.le, front);
    if max(le.x, max(le.y, le.z)) <= 0.0 {
        return;
    }
    let contrib = le * (cc.image_to_surface / (e.direct_pdf_a * f32(frame.light_paths)));
    atomicAdd(&counters[COUNT_SHADOW_RAYS], 1u);
    if is_non_finite3(contrib) {
        atomicAdd(&counters[COUNT_NAN], 1u);
        return;
    }
    if !trace_any(cc.ray) {
        splat_add(cc.pixel, contrib);
    }
    report_cut_short();
}

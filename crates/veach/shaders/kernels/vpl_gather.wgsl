// Virtual point light gather (vpl): every camera path stopped at its first non-delta vertex
// (PATH_GATHER) is connected to every virtual point light of this pass, VPL_CHUNK of them per
// dispatch (from counters[COUNT_GATHER] on; the host alternates this kernel with
// vpl_next_chunk until all are done), adding to the path's radiance — the stored vertices
// of frame.light_paths light subpaths, shared by all pixels — by the same connection routine
// as bidirectional path tracing (technique t = 2, no MIS), with its shadow ray traced here:
//   L += β_camera · Σ_v β_v · min(1, C / max(term_v)) · term_v / light_paths,
//   term_v = f_camera · G · f_v (the connection term, clamped to C = frame.vpl_clamp).
// What clamping removes from unoccluded connections is added to film_loss at the pixel, so
// the bias is measured: film + loss is the unclamped estimate.
// Dispatch: one invocation per path slot (frame.path_count), 2D grid of 64-wide workgroups.
// Reads: scene, frame, paths (state, ray and hit), light_vertices, counters[COUNT_VPLS],
// counters[COUNT_GATHER].
// Writes: paths[].radiance, film_loss, counters[COUNT_SHADOW_RAYS], counters[COUNT_CUT_SHORT].
#import connect
#import shade
#import intersect
#import cut_short
#import math


// Per pixel: rgb sum over passes of the contribution removed by clamping.
@group(1) @binding(16) var<storage, read_write> film_loss: array<vec4<f32>>;

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = grid_index(gid, groups);
    if i >= frame.path_count {
        return;
    }
    var st = paths[i].state;
    if (st.flags & PATH_GATHER) == 0u {
        return;
    }
    let sp = shading_point(paths[i].hit, paths[i].ray);
    let m = sp.m;
    let wo = sp.wo;
    let ns = sp.ns;
    let beta = st.throughput.xyz * (1.0 / f32(frame.light_paths));
    let edges = st.bounce + 1u;
    let first = atomicLoad(&counters[COUNT_GATHER]);
    let end = min(atomicLoad(&counters[COUNT_VPLS]), first + VPL_CHUNK);
    var sum = vec3<f32>(0.0);
    var loss = vec3<f32>(0.0);
    var traced = 0u;
    var v = first;
    for (; v < end; v++) {
        let lv = light_vertices[v];
        if bitcast<u32>(lv.wo.w) + 1u + edges > frame.max_depth {
            continue;
        }
        let c = connect_vertices(m, sp.p, ns, sp.ng, wo, vec2<f32>(0.0), lv);
        let full = beta * lv.throughput.xyz * c.term;
        if !c.valid || !(max3(full) > 0.0) {
            continue;
        }
        let peak = max3(c.term);
        let kept = select(full, full * (frame.vpl_clamp / peak), peak > frame.vpl_clamp);
        traced += 1u;
        let o = offset_ray_origin(sp.p, select(-sp.ng, sp.ng, dot(sp.ng, c.dir) > 0.0));
        let lng = lv.geo_normal.xyz;
        let end = offset_ray_origin(lv.position.xyz, select(-lng, lng, dot(lng, c.dir) < 0.0));
        if !trace_any(Ray(vec4<f32>(o, 0.0), vec4<f32>(end - o, 1.0))) {
            sum += kept;
            loss += full - kept;
        }
    }
    atomicAdd(&counters[COUNT_SHADOW_RAYS], traced);
    // The loop over the chunk's lights ended early: the driver's loop limit (intersect.wgsl).
    if v < end {
        traversals_cut_short += 1u;
    }
    report_cut_short();
    st.radiance = vec4<f32>(st.radiance.xyz + sum, 0.0);
    paths[i].state = st;
    if max3(loss) > 0.0 && !is_non_finite(loss.x + loss.y + loss.z) {
        let pixel = st.pixel;
        film_loss[pixel] += vec4<f32>(loss, 0.0);
    }
}

// Vertex merging (vcm, ppm): a camera vertex gathers the light vertices of this sub-pass
// within the pass's merge radius r (the grid of grid.wgsl), a density estimate of the light
// its BSDF reflects (SmallVCM's MergeAtVertex, the kernel constant over the disc):
//   L += β_camera · Σ_v w_v · f(wo, wi_v) · β_v / (π r² N),   N = frame.path_count,
// wi_v the light vertex's incoming direction, β_v its throughput, w_v the merge's MIS weight
// (weight_merge, bpt.wgsl; 1 with TECHNIQUE_NO_MIS). A merged path has the light vertex's
// edges plus the camera vertex's, at most frame.max_depth. Two variants, by the pipeline
// constant GATHERED: vcm runs it at every bounce before camera shading, over the queued hits
// (the path's state is still the one it arrived with); ppm once after the bounces, over the
// paths that camera shading stopped at their first non-delta vertex (PATH_GATHER).
// The gather is one loop over the entries of the query's buckets; lavapipe's loop budget
// ending it early (a radius holding tens of thousands of vertices) is counted in
// counters[COUNT_CUT_SHORT] and fails the render (Error::LoopLimit).
// Dispatch: vcm indirect, one invocation per entry of the current queue (counters[COUNT_CUR]); ppm
// one invocation per path slot (frame.path_count), 2D grid of 64-wide workgroups.
// Reads: scene, frame, queues (the current one), path_mis, light_vertices,
// light_vertex_vm, merge_grid, merge_points. Writes: paths (their radiance), counters (COUNT_CUT_SHORT).
#import grid
#import shade
#import bsdf
#import math

// Over the paths stopped for the gather (ppm), else over the extension queue (vcm).
override GATHERED: bool = false;

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    var pi = 0u;
    if GATHERED {
        pi = grid_index(gid, groups);
        if pi >= frame.path_count {
            return;
        }
    } else {
        let q = queue_entry(gid, groups, COUNT_CUR);
        if q == NO_ENTRY {
            return;
        }
        pi = queue_cur_at(q);
    }
    let st = paths[pi].state;
    if GATHERED && (st.flags & PATH_GATHER) == 0u {
        return;
    }
    let h = paths[pi].hit;
    if h.prim == NO_HIT {
        return;
    }
    let sp = shading_point(h, paths[pi].ray);
    if bsdf_is_delta(sp.m) {
        return;
    }
    let edges = st.bounce + 1u;
    let mis_on = (frame.techniques & TECHNIQUE_NO_MIS) == 0u;
    var cam = vec3<f32>(0.0);
    if mis_on {
        let pm = load_path_mis(pi);
        cam = mis_after_hit(vec3<f32>(pm.dvcm, pm.dvc, st.radiance.w), h.t, abs(dot(sp.ns, sp.wo)), true);
    }
    let r2 = frame.merge_radius * frame.merge_radius;
    let g = grid_query(sp.p);
    var sum = vec3<f32>(0.0);
    // The query's corner cells 0 … 7, each bucket's entries [e, end).
    var corner = 0u;
    var e = 0u;
    var end = 0u;
    loop {
        if e >= end {
            if corner >= 8u {
                break;
            }
            let b = grid_query_bucket(g, corner);
            corner += 1u;
            if b != NO_BUCKET {
                let range = grid_bucket_range(b);
                e = range.x;
                end = range.y;
            }
            continue;
        }
        let entry = grid_entry(e);
        e += 1u;
        let d = entry.xyz - sp.p;
        if dot(d, d) > r2 {
            continue;
        }
        let v = bitcast<u32>(entry.w);
        let lv = light_vertices[v];
        if bitcast<u32>(lv.wo.w) + edges > frame.max_depth {
            continue;
        }
        let wi = lv.wo.xyz;
        if !sides_agree(sp.ns, sp.ng, sp.wo, wi) {
            continue;
        }
        let f = bsdf_eval_pdf(sp.m, sp.ns, sp.wo, wi, BSDF_RADIANCE);
        if max3(f.xyz) <= 0.0 {
            continue;
        }
        var w = 1.0;
        if mis_on {
            let rev = bsdf_pdf(sp.m, sp.ns, wi, sp.wo);
            w = weight_merge(vec3<f32>(lv.normal.w, lv.geo_normal.w, light_vertex_vm[v]), cam, f.w, rev);
        }
        sum += f.xyz * lv.throughput.xyz * w;
    }
    // The loop ended before the last bucket's last entry: the driver's loop limit.
    if e < end || corner < 8u {
        atomicAdd(&counters[COUNT_CUT_SHORT], 1u);
    }
    let c = st.throughput.xyz * sum / (PI * r2 * f32(frame.path_count));
    if max3(c) > 0.0 {
        paths[pi].state.radiance = vec4<f32>(st.radiance.xyz + c, st.radiance.w);
    }
}

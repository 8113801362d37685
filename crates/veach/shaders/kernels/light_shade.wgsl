// Light subpath shading stage (lt, bpt, vpl): at each hit of a light subpath, updates the MIS
// quantities, stores the vertex for connections (bpt: in its slot, counted for the light vertex
// cache; vpl: in the shared set), connects it to the camera (t = 1, light tracing: a shadow
// ray whose contribution is splatted at the vertex's pixel; vpl: only at vertices reached
// through a delta bounce, the caustics no other vpl technique samples), and samples the
// adjoint BSDF (importance transport, shading-normal corrected) to continue. With vertex
// merging (TECHNIQUE_MERGE) a stored vertex keeps its dVM in light_vertex_vm, and vertices
// are stored while a merge can still use them (b + 1 ≤ max_depth edges: a merge adds the
// camera subpath's, at least one).
// A vertex reached after b bounces is b + 1 edges from the light; connecting it to the camera
// makes a path of b + 2 edges, so it is connected if b + 2 ≤ max_depth and extended if
// b + 3 ≤ max_depth.
// t = 1 (SmallVCM's ConnectToCamera), with d_img the image-plane distance in pixels:
//   image_to_surface = d_img² / cos³_cam · |cos_surf| / d²   (the camera's pdf_a of the vertex)
//   contribution = w · β · f · image_to_surface / light_paths
//   w = 1 / (1 + mis(image_to_surface / light_paths) · (dVCM + dVC · mis(pdf_rev)))
// Dispatch: indirect, one invocation per entry of the current queue (counters[COUNT_CUR]).
// Reads: scene, frame.
// Writes: paths (state and ray; reads the hit), path_mis, light_vertices, light_vertex_vm
// (with merging), queues (reads the current one, appends to the next), shadow_queue (its
// technique fields with per-technique images), counters.
#import bpt
#import grid
#import shade
#import lights
#import bsdf
#import rng
#import math


@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let q = queue_entry(gid, groups, COUNT_CUR);
    if q == NO_ENTRY {
        return;
    }
    let pi = queue_cur_at(q);
    let h = paths[pi].hit;
    if h.prim == NO_HIT {
        return;
    }
    var st = paths[pi].state;
    let ray = paths[pi].ray;
    let bounce = st.bounce;
    var rng = path_rng_resume(st.rng, st.pixel, true);
    rng_dimension(&rng, bounce_dimension(bounce, true));
    var beta = st.throughput.xyz;
    let pm = load_path_mis(pi);
    let light_flags = pm.light_flags;
    var stored = pm.stored;

    let sp = shading_point(h, ray); // light subpath rays are unit length
    let m = sp.m;
    let wo = sp.wo;
    let ns = sp.ns;
    let finite = (light_flags & LIGHT_PATH_FINITE) != 0u;
    var mq = mis_after_hit(vec3<f32>(pm.dvcm, pm.dvc, st.radiance.w), h.t, abs(dot(ns, wo)), bounce > 0u || finite);
    let merging = (frame.techniques & TECHNIQUE_MERGE) != 0u;
    let edges = bounce + 1u;

    if !bsdf_is_delta(m) {
        // Store the vertex for connections from camera vertices.
        if frame.light_store != LIGHT_STORE_NONE && edges + select(2u, 1u, merging) <= frame.max_depth && stored < frame.max_depth {
            // The material index, or with textures the triangle and the barycentrics, from
            // which connections evaluate the material at this point (connect.wgsl).
            var at = vec2<u32>(sp.material, 0u);
#if HAS_TEXTURES
            at = vec2<u32>(h.prim, pack2x16unorm(vec2<f32>(h.b1, h.b2)));
#endif
            let v = LightVertex(
                vec4<f32>(sp.p, bitcast<f32>(at.x)),
                vec4<f32>(ns, mq.x),
                vec4<f32>(sp.ng, mq.y),
                vec4<f32>(wo, bitcast<f32>(edges)),
                vec4<f32>(beta, bitcast<f32>(at.y)),
            );
            if frame.light_store == LIGHT_STORE_CACHE {
                // The light vertex cache's size (an integer sum: the same in any order).
                atomicAdd(&counters[COUNT_VPLS], 1u);
            }
            if frame.light_store == LIGHT_STORE_SHARED {
                // One shared set: the buffer holds path_count · max_depth vertices, and a
                // light subpath stores at most max_depth − 2 of them.
                light_vertices[atomicAdd(&counters[COUNT_VPLS], 1u)] = v;
            } else {
                light_vertices[pi * frame.max_depth + stored] = v;
                if merging {
                    light_vertex_vm[pi * frame.max_depth + stored] = mq.z;
                }
            }
            stored += 1u;
        }
        // t = 1: connect to the camera.
        // vpl: only the vertices reached through a delta bounce (L S+ D E: no other technique
        // of it samples those paths, so no MIS).
        let after_delta = (st.flags & PATH_AFTER_DELTA) != 0u;
        let to_camera = (frame.techniques & TECHNIQUE_CAMERA) != 0u
            || ((frame.techniques & TECHNIQUE_CAMERA_AFTER_DELTA) != 0u && after_delta);
        if to_camera && edges + 1u <= frame.max_depth {
            let cc = connect_to_camera(sp.p, ns, sp.ng);
            if cc.valid && sides_agree(ns, sp.ng, wo, cc.wc) {
                let f = bsdf_eval(m, ns, wo, cc.wc, BSDF_IMPORTANCE) * shading_correction(wo, cc.wc, ns, sp.ng);
                let rev_pdf = bsdf_pdf(m, ns, cc.wc, wo);
                let w = weight_camera(mq.xy, cc.image_to_surface, rev_pdf);
                let contrib = beta * f * (w * cc.image_to_surface / f32(frame.light_paths));
                if max3(contrib) > 0.0 {
                    enqueue_shadow(cc.ray, contrib, cc.pixel, w, technique_tag(edges + 1u, edges + 1u));
                }
            }
        }
    }

    // Continue by sampling the adjoint BSDF.
    if edges + 2u <= frame.max_depth {
        let bs = bsdf_sample(m, ns, wo, rng_next_3d(&rng), BSDF_IMPORTANCE);
        var eta2 = 1.0;
        if scatter(sp, bs, true, pi, bounce, &beta, &eta2, &mq, &rng) {
            st.throughput = vec4<f32>(beta, 0.0);
            st.bounce = bounce + 1u;
            st.flags = select(0u, PATH_AFTER_DELTA, (bs.flags & BSDF_DELTA) != 0u);
            st.radiance.w = mq.z;
            st.rng = rng.state;
            paths[pi].state = st;
            store_path_mis(pi, PathMis(mq.x, mq.y, stored, light_flags));
            return;
        }
    }
    st.rng = rng.state;
    paths[pi].state = st;
    store_path_mis(pi, PathMis(mq.x, mq.y, stored, light_flags));
}

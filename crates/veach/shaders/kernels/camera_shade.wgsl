// Camera subpath shading stage of every method with camera subpaths (pt, bpt, vpl — each a set
// of techniques in Frame.techniques; its variants are fixed by the pipeline constants below
// and bpt.wgsl's CAMERA_SIDE_ONLY, which the method's plan picks: integrators/plan.rs): at
// each hit of a camera
// subpath, the MIS quantities are updated and every enabled technique that ends here is
// evaluated, then the BSDF is sampled to continue. With t = bounce + 2 camera vertices here
// (the pinhole counts) and path length k = s + t − 1 edges:
//   s = 0  emission at this vertex:            w = 1 / (1 + mis(pdf_direct_a)·dVCM + mis(pdf_emit)·dVC)
//   s = 1  light sampling (shadow ray):         w = 1 / (1 + mis(pdf_bsdf / pdf_light)
//                                                    + mis(pdf_emit cos_v / (pdf_light cos_l))·(dVCM + dVC·mis(pdf_rev)))
//   s ≥ 2  connection to each stored vertex of this slot's light subpath, or to vertices drawn
//          from the light vertex cache (shadow ray):
//          w = 1 / (1 + mis(pdf_cam→light_a)·(dVCM_l + dVC_l·mis(pdf_rev_l))
//                     + mis(pdf_light→cam_a)·(dVCM_c + dVC_c·mis(pdf_rev_c)))
// (SmallVCM's GetLightRadiance, DirectIllumination and ConnectVertices without merging.)
// Emission goes to the path's radiance; shadow-ray contributions are splatted at the path's
// pixel (a path queues several per bounce).
// Dispatch: indirect, one invocation per entry of the current queue (counters[COUNT_CUR]).
// Reads: scene (with its lights), frame, light_vertices.
// Writes: paths (state and ray; reads the hit), path_mis, queues (reads the current one,
// appends to the next), shadow_queue (its technique fields with per-technique images),
// film_techniques (these two with per-technique images), film_sq (the AOVs, with AOVs on),
// counters.
#import connect
#import shade
#import splat
#import lights
#import bsdf
#import rng
#import math
#import converge

// Connections to stored light vertices (s ≥ 2: bpt). Off for path tracing and virtual point
// lights: the connection loop is compiled out.
override CONNECTIONS: bool = true;
// Shadow rays add to the path's own radiance through the `shadow` stage (pt, vpl: at most one
// per path and bounce), else to the pixel's splat through `splat_shadow` (bpt: several).
override SHADOW_TO_PATH: bool = false;
// Paths stop at their first non-delta vertex for the virtual point light gather (vpl).
override GATHER: bool = false;

// What a connection needs of the camera vertex: material, position, shading normal (on the
// geometric normal's side of wo), geometric normal, direction back along the subpath, MIS
// quantities after the hit, throughput, pixel and edges from the camera.
struct CameraVertex {
    m: Material,
    p: vec3<f32>,
    ns: vec3<f32>,
    ng: vec3<f32>,
    wo: vec3<f32>,
    mq: vec2<f32>,
    beta: vec3<f32>,
    pixel: u32,
    edges: u32,
}

// Technique (s ≥ 2, t ≥ 2): camera vertex cv connected to light vertex lv, its contribution
// times `scale` queued as a shadow ray if the path is not too long.
fn connect_to_light_vertex(cv: CameraVertex, lv: LightVertex, scale: f32) {
    let light_edges = bitcast<u32>(lv.wo.w);
    if light_edges + 1u + cv.edges > frame.max_depth {
        return;
    }
    let c = connect_vertices(cv.m, cv.p, cv.ns, cv.ng, cv.wo, cv.mq, lv);
    let contrib = cv.beta * lv.throughput.xyz * c.term * (c.w * scale);
    if c.valid && max3(contrib) > 0.0 {
        enqueue_shadow_between(cv.p, cv.ng, lv.position.xyz, lv.geo_normal.xyz, true, contrib, cv.pixel, c.w, technique_tag(light_edges + 1u, light_edges + 1u + cv.edges));
    }
}

#if HAS_ENVIRONMENT
// s = 0 for a camera subpath that escaped: the environment's radiance along its ray, weighted
// against light sampling (pdf_w) and light subpaths from the environment (pdf_w over the
// area of their disk) with the MIS quantities of its last vertex, not updated for the escape
// (an infinite light's pdfs are per solid angle: SmallVCM's background light). Seen directly
// from the camera (bounce 0) it has weight 1: no other technique samples that path.
fn escape_to_environment(pi: u32) {
    if (frame.techniques & TECHNIQUE_EMISSION) == 0u {
        return;
    }
    var st = paths[pi].state;
    let l = environment_light();
    let e = env_lookup(l, paths[pi].ray.direction.xyz);
    if max3(e.le) <= 0.0 {
        return;
    }
    var w = 1.0;
    if st.bounce > 0u {
        let pm = load_path_mis(pi);
        let direct = l.pick_pdf * e.pdf_w;
        w = weight_emission(vec2<f32>(pm.dvcm, pm.dvc), direct, direct / (PI * l.area * l.area));
    }
    let c = st.throughput.xyz * e.le * w;
    st.radiance = vec4<f32>(st.radiance.xyz + c, 0.0);
    paths[pi].state = st;
    technique_add(technique_tag(0u, st.bounce + 1u), st.pixel, c, w);
}
#endif

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let q = queue_entry(gid, groups, COUNT_CUR);
    if q == NO_ENTRY {
        return;
    }
    let pi = queue_cur_at(q);
    let h = paths[pi].hit;
    if h.prim == NO_HIT {
#if HAS_ENVIRONMENT
        escape_to_environment(pi);
#endif
        return;
    }
    var st = paths[pi].state;
    let ray = paths[pi].ray;
    let bounce = st.bounce;
    var rng = path_rng_resume(st.rng, st.pixel, false);
    let dim = bounce_dimension(bounce, false);
    rng_dimension(&rng, dim);
    let pixel = st.pixel;
    var beta = st.throughput.xyz;
    var radiance = st.radiance.xyz;
    let pm = load_path_mis(pi);

    let sp = shading_point(h, ray);
    let m = sp.m;
    let wo = sp.wo;
    let ns = sp.ns;
    var mq = mis_after_hit(vec3<f32>(pm.dvcm, pm.dvc, st.radiance.w), h.t, abs(dot(ns, wo)), true);
    let edges = bounce + 1u;

    // s = 0: emission.
    let front = dot(sp.ng, wo) > 0.0;
    if (frame.techniques & TECHNIQUE_EMISSION) != 0u && max3(m.emission.xyz) > 0.0 && (front || m.emission.w > 0.5) {
        var w = 1.0;
        let li = triangle_light(h.prim);
        if bounce > 0u && li != NO_LIGHT {
            let pdfs = triangle_emission_pdfs(li, sp.ng, wo);
            w = weight_emission(mq.xy, pdfs.x, pdfs.y);
        }
        radiance += beta * m.emission.xyz * w;
        technique_add(technique_tag(0u, edges), pixel, beta * m.emission.xyz * w, w);
    }

    let non_delta = !bsdf_is_delta(m);
    // AOVs: the first hit's distance, and at the first non-delta vertex (through mirrors and
    // glass, as Open Image Denoise defines its auxiliary images) the base colour as albedo and
    // the shading normal facing the ray.
    if AOVS && frame.aovs != 0u {
        if bounce == 0u {
            aov_add(pixel, AOV_DEPTH, vec3<f32>(h.t, 0.0, 0.0), 1u);
        }
        if non_delta && (st.flags & PATH_AOV_DONE) == 0u {
            aov_add(pixel, AOV_ALBEDO, m.base_color.xyz, 3u);
            aov_add(pixel, AOV_NORMAL, select(-ns, ns, dot(ns, wo) >= 0.0) + 1.0, 3u);
            st.flags |= PATH_AOV_DONE;
        }
    }
    let shadow_to = select(pixel, pi, SHADOW_TO_PATH);
    // s = 1: light sampling.
    if (frame.techniques & TECHNIQUE_NEE) != 0u && non_delta && edges + 1u <= frame.max_depth && frame.light_count > 0u {
        let pick = draw_light(&rng, SOBOL, frame.light_count);
        let li = pick.index;
        let ls = sample_light(li, sp.p, pick.u);
        if ls.valid {
            let ep = bsdf_eval_pdf(m, ns, wo, ls.wi, BSDF_RADIANCE);
            if max3(ep.xyz) > 0.0 && sides_agree(ns, sp.ng, wo, ls.wi) {
                let cos_v = abs(dot(ns, ls.wi));
                // The reverse pdf enters only the light-side techniques' weights.
                var rev = 0.0;
                if !CAMERA_SIDE_ONLY {
                    rev = bsdf_pdf(m, ns, ls.wi, wo);
                }
                let w = weight_nee(mq.xy, ep.w, rev, ls.pdf_w, ls.emission_pdf_w, cos_v, ls.cos_light, ls.is_delta);
                let contrib = beta * ep.xyz * ls.li * (w * cos_v / ls.pdf_w);
                if max3(contrib) > 0.0 {
                    let tag = technique_tag(1u, edges + 1u);
                    if ls.dist >= F32_MAX {
                        // A directional light: an unbounded ray towards it.
                        let o = offset_ray_origin(sp.p, select(-sp.ng, sp.ng, dot(sp.ng, ls.wi) > 0.0));
                        enqueue_shadow(Ray(vec4<f32>(o, 0.0), vec4<f32>(ls.wi, F32_MAX)), contrib, shadow_to, w, tag);
                    } else {
                        enqueue_shadow_between(sp.p, sp.ng, ls.point, ls.n, !ls.is_delta, contrib, shadow_to, w, tag);
                    }
                }
            }
        }
    }

    // s ≥ 2: connections to the stored vertices of this slot's light subpath, or to vertices
    // drawn from the light vertex cache.
    if CONNECTIONS && non_delta {
        let cv = CameraVertex(m, sp.p, ns, sp.ng, wo, mq.xy, beta, pixel, edges);
        if frame.light_store == LIGHT_STORE_CACHE {
            // The cache is every slot's stored vertices (V of them, counted in
            // counters[COUNT_VPLS], from N = path_count light subpaths). Each of `picks` draws
            // takes a slot j uniformly and one of its c_j vertices uniformly, so c_j times the
            // connection, over picks, is an unbiased estimate of the sum over one light
            // subpath's vertices. picks ≈ V / N, the mean stored vertex count, keeps the
            // connection techniques' MIS weights those of one subpath per camera path; the
            // weights sum to 1 either way. Slots rather than an atomically appended list keep
            // a render deterministic. (The modulo draws are nonuniform by at most N / 2^32,
            // relative: 2.4e-4 at 2^20 paths in flight.) Each draw is the subgroup's first
            // active lane's (first_lane, where the adapter has subgroups), so that the lanes
            // load one light vertex, not one scattered cache miss each: a camera vertex's draw
            // is still uniform and independent of its own path, so every pixel's estimate is
            // distributed as before; the camera vertices of a subgroup share their connections'
            // light vertices, as all pixels share a sub-pass's light subpaths anyway.
            let cached = atomicLoad(&counters[COUNT_VPLS]);
            if cached > 0u {
                let n = frame.path_count;
                let picks = clamp(u32(round(f32(cached) / f32(n))), 1u, frame.max_depth);
                // Hashed picks, from dimensions of their own (the sobol sampler's
                // rng_next_u32): those after dim + 2 would reach the next vertex's.
                rng_dimension(&rng, 0x80000000u | (bounce << 16u));
                for (var d = 0u; d < picks; d++) {
                    let j = first_lane(rng_next_u32(&rng) % n);
                    let c = path_mis_stored(j);
                    if c > 0u {
                        let k = first_lane(rng_next_u32(&rng) % c);
                        connect_to_light_vertex(cv, light_vertices[j * frame.max_depth + k], f32(c) / f32(picks));
                    }
                }
            }
        } else {
            let count = pm.stored;
            for (var k = 0u; k < count; k++) {
                connect_to_light_vertex(cv, light_vertices[pi * frame.max_depth + k], 1.0);
            }
        }
    }

    // BSDF sampling of the next direction.
    var bs = bsdf_failed();
    if edges + 1u <= frame.max_depth {
        rng_dimension(&rng, dim + 2u);
        bs = bsdf_sample(m, ns, wo, rng_next_3d(&rng), BSDF_RADIANCE);
    }

    // Virtual point lights: the vpl_gather stage connects a non-delta vertex to every VPL
    // (the hit and ray stay in its slot), which estimates what its non-delta
    // lobes reflect. A material with delta lobes too (a smooth plastic, glass over a base) is
    // split by the lobe the sample chose: a delta lobe continues the path (its weight is that
    // lobe's share), a non-delta one stops it for the gather with the throughput over the
    // probability 1 − p_delta of that choice. Both parts are then estimated without bias.
    if GATHER && non_delta && (bs.flags & BSDF_DELTA) == 0u {
        var p_non_delta = 1.0;
        if edges + 1u <= frame.max_depth && bsdf_has_delta(m) {
            p_non_delta = 1.0 - bsdf_delta_probability(m, ns, wo);
        }
        st.throughput = vec4<f32>(beta / p_non_delta, st.throughput.w);
        st.radiance = vec4<f32>(radiance, 0.0);
        st.flags |= PATH_GATHER;
        st.rng = rng.state;
        paths[pi].state = st;
        return;
    }

    var eta2 = st.throughput.w;
    if scatter(sp, bs, false, pi, bounce, &beta, &eta2, &mq, &rng) {
        st.throughput = vec4<f32>(beta, eta2);
        st.bounce = bounce + 1u;
        st.flags &= PATH_AOV_DONE;
        st.rng = rng.state;
        st.radiance = vec4<f32>(radiance, mq.z);
        paths[pi].state = st;
        store_path_mis_quantities(pi, mq.xy);
        return;
    }
    st.radiance = vec4<f32>(radiance, 0.0);
    st.rng = rng.state;
    paths[pi].state = st;
    // Only the MIS quantities: other invocations read the slot's stored light vertex count
    // for the light vertex cache.
    store_path_mis_quantities(pi, mq.xy);
}

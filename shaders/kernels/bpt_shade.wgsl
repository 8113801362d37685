// Camera subpath shading stage of every method with camera subpaths (pt, bpt, vpl — each a set
// of techniques in Frame.techniques): at each hit of a camera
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
// Dispatch: indirect, one invocation per entry of queue_cur (counters[COUNT_CUR]).
// Reads: scene, lights, frame, queue_cur, paths, path_rays, path_hits, path_mis,
// light_vertices. Writes: paths, path_rays, path_mis, queue_next, shadow_queue, counters.
#import connect
#import splat
#import lights
#import bsdf
#import rng
#import math

override HAS_TRANSMISSION: bool = true;
override HAS_PUNCTUAL: bool = true;
// False in the pipeline for path tracing and virtual point lights, which never connect to
// stored light vertices here: the connection loop is compiled out.
override CONNECTIONS: bool = true;

fn queue_shadow(from_p: vec3<f32>, ng: vec3<f32>, to_p: vec3<f32>, to_n: vec3<f32>, end_offset: bool, contrib: vec3<f32>, pixel: u32, w: f32, tag: u32) {
    let ng_out = select(-ng, ng, dot(ng, to_p - from_p) > 0.0);
    let o = offset_ray_origin(from_p, ng_out);
    var end = to_p;
    if end_offset {
        end = offset_ray_origin(to_p, select(-to_n, to_n, dot(to_n, from_p - to_p) > 0.0));
    }
    let s = atomicAdd(&counters[COUNT_SHADOW], 1u);
    shadow_queue[s] = ShadowRay(Ray(vec4<f32>(o, 0.0), vec4<f32>(end - o, 1.0)), vec4<f32>(contrib, bitcast<f32>(pixel)));
    if tag != NO_TAG {
        shadow_extra[s] = vec4<f32>(w, bitcast<f32>(tag), 0.0, 0.0);
    }
}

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
        queue_shadow(cv.p, cv.ng, lv.position.xyz, lv.geo_normal.xyz, true, contrib, cv.pixel, c.w, technique_tag(light_edges + 1u, light_edges + 1u + cv.edges));
    }
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let q = queue_entry(gid, groups, COUNT_CUR);
    if q == NO_ENTRY {
        return;
    }
    let pi = queue_cur[q];
    let h = path_hits[pi];
    if h.prim == NO_HIT {
        return;
    }
    var st = paths[pi];
    let ray = path_rays[pi];
    var rng = Rng(st.info.w);
    let bounce = st.info.y;
    let pixel = st.info.x;
    var beta = st.throughput.xyz;
    var radiance = st.radiance.xyz;
    let pm = path_mis[pi];

    let sp = surface_point(h);
    var m = scene_material(sp.material);
    if !HAS_TRANSMISSION {
        m.params.z = 0.0;
    }
    let wo = -ray.direction.xyz; // unit
    let ns = select(-sp.ns, sp.ns, dot(sp.ns, sp.ng) >= 0.0);
    var mq = mis_after_hit(pm.xy, h.t, abs(dot(ns, wo)), true);
    let edges = bounce + 1u;

    // s = 0: emission.
    let front = dot(sp.ng, wo) > 0.0;
    if (frame.techniques & TECHNIQUE_EMISSION) != 0u && max3(m.emission.xyz) > 0.0 && (front || m.emission.w > 0.5) {
        var w = 1.0;
        let li = triangle_light(h.prim);
        if bounce > 0u && li != NO_LIGHT {
            let pdfs = triangle_emission_pdfs(li, sp.ng, wo);
            w = weight_emission(mq, pdfs.x, pdfs.y);
        }
        radiance += beta * m.emission.xyz * w;
        technique_add(technique_tag(0u, edges), pixel, beta * m.emission.xyz * w, w);
    }

    let non_delta = !bsdf_is_delta(m);
    let vpl = (frame.techniques & TECHNIQUE_VPL) != 0u;
    // Shadow rays add to the pixel's splat (bpt: several per path), or, with only the
    // camera-side techniques on (pt, vpl: at most one per path and bounce), to the path's own
    // radiance through the `shadow` stage.
    let shadow_to = select(pixel, pi, camera_side_only());
    // s = 1: light sampling.
    if (frame.techniques & TECHNIQUE_NEE) != 0u && non_delta && edges + 1u <= frame.max_depth && frame.light_count > 0u {
        let li = pick_light(rng_next_f32(&rng), frame.light_count);
        let ls = sample_light(li, sp.p, rng_next_2d(&rng));
        if ls.valid && (HAS_PUNCTUAL || !ls.is_delta) {
            let ep = bsdf_eval_pdf(m, ns, wo, ls.wi, BSDF_RADIANCE);
            if max3(ep.xyz) > 0.0 && sides_agree(ns, sp.ng, wo, ls.wi) {
                let cos_v = abs(dot(ns, ls.wi));
                let rev = bsdf_pdf(m, ns, ls.wi, wo);
                let w = weight_nee(mq, ep.w, rev, ls.pdf_w, ls.emission_pdf_w, cos_v, ls.cos_light, ls.is_delta);
                let contrib = beta * ep.xyz * ls.li * (w * cos_v / ls.pdf_w);
                if max3(contrib) > 0.0 {
                    if ls.dist >= F32_MAX {
                        let o = offset_ray_origin(sp.p, select(-sp.ng, sp.ng, dot(sp.ng, ls.wi) > 0.0));
                        let s = atomicAdd(&counters[COUNT_SHADOW], 1u);
                        shadow_queue[s] = ShadowRay(Ray(vec4<f32>(o, 0.0), vec4<f32>(ls.wi, F32_MAX)), vec4<f32>(contrib, bitcast<f32>(shadow_to)));
                        let tag = technique_tag(1u, edges + 1u);
                        if tag != NO_TAG {
                            shadow_extra[s] = vec4<f32>(w, bitcast<f32>(tag), 0.0, 0.0);
                        }
                    } else {
                        queue_shadow(sp.p, sp.ng, ls.point, ls.n, !ls.is_delta, contrib, shadow_to, w, technique_tag(1u, edges + 1u));
                    }
                }
            }
        }
    }

    // s ≥ 2: connections to the stored vertices of this slot's light subpath, or to vertices
    // drawn from the light vertex cache.
    if CONNECTIONS && (frame.techniques & TECHNIQUE_CONNECT) != 0u && non_delta {
        let cv = CameraVertex(m, sp.p, ns, sp.ng, wo, mq, beta, pixel, edges);
        if (frame.techniques & TECHNIQUE_CACHE) != 0u {
            // The cache is every slot's stored vertices (V of them, counted in
            // counters[COUNT_VPLS], from N = path_count light subpaths). Each of `picks` draws
            // takes a slot j uniformly and one of its c_j vertices uniformly, so c_j times the
            // connection, over picks, is an unbiased estimate of the sum over one light
            // subpath's vertices. picks ≈ V / N, the mean stored vertex count, keeps the
            // connection techniques' MIS weights those of one subpath per camera path; the
            // weights sum to 1 either way. Slots rather than an atomically appended list keep
            // a render deterministic. (The modulo draws are nonuniform by at most N / 2^32,
            // relative: 2.4e-4 at 2^20 paths in flight.)
            let cached = atomicLoad(&counters[COUNT_VPLS]);
            if cached > 0u {
                let n = frame.path_count;
                let picks = clamp(u32(round(f32(cached) / f32(n))), 1u, frame.max_depth);
                for (var d = 0u; d < picks; d++) {
                    let j = rng_next_u32(&rng) % n;
                    let c = bitcast<u32>(path_mis[j].z);
                    if c > 0u {
                        let k = rng_next_u32(&rng) % c;
                        connect_to_light_vertex(cv, light_vertices[j * frame.max_depth + k], f32(c) / f32(picks));
                    }
                }
            }
        } else {
            let count = bitcast<u32>(pm.z);
            for (var k = 0u; k < count; k++) {
                connect_to_light_vertex(cv, light_vertices[pi * frame.max_depth + k], 1.0);
            }
        }
    }

    // BSDF sampling of the next direction.
    var bs = bsdf_failed();
    if edges + 1u <= frame.max_depth {
        let u = vec3<f32>(rng_next_f32(&rng), rng_next_f32(&rng), rng_next_f32(&rng));
        bs = bsdf_sample(m, ns, wo, u, BSDF_RADIANCE);
    }

    // Virtual point lights: the vpl_gather stage connects a non-delta vertex to every VPL
    // (the hit and ray stay in path_hits and path_rays), which estimates what its non-delta
    // lobes reflect. A material with delta lobes too (a smooth plastic, glass over a base) is
    // split by the lobe the sample chose: a delta lobe continues the path (its weight is that
    // lobe's share), a non-delta one stops it for the gather with the throughput over the
    // probability 1 − p_delta of that choice. Both parts are then estimated without bias.
    if vpl && non_delta && (bs.flags & BSDF_DELTA) == 0u {
        var p_non_delta = 1.0;
        if edges + 1u <= frame.max_depth && bsdf_has_delta(m) {
            p_non_delta = 1.0 - bsdf_delta_probability(m, ns, wo);
        }
        st.throughput = vec4<f32>(beta / p_non_delta, 0.0);
        st.radiance = vec4<f32>(radiance, 0.0);
        st.info = vec4<u32>(pixel, bounce, st.info.z | PATH_GATHER, rng.state);
        paths[pi] = st;
        return;
    }

    if bs.pdf_w > 0.0 && max3(bs.weight) > 0.0 && sides_agree(ns, sp.ng, wo, bs.wi) {
        beta *= bs.weight;
        let delta = (bs.flags & BSDF_DELTA) != 0u;
        var rev = bs.pdf_w;
        if !delta {
            rev = bsdf_pdf(m, ns, bs.wi, wo);
        }
        mq = mis_after_scatter(mq, abs(dot(ns, bs.wi)), bs.pdf_w, rev, delta);
        let alive = russian_roulette(&beta, &rng, bounce);
        if alive {
            path_rays[pi] = spawn_ray(sp.p, sp.ng, bs.wi);
            st.throughput = vec4<f32>(beta, 0.0);
            st.info = vec4<u32>(pixel, bounce + 1u, 0u, rng.state);
            st.radiance = vec4<f32>(radiance, 0.0);
            paths[pi] = st;
            path_mis[pi].x = mq.x;
            path_mis[pi].y = mq.y;
            append_next(pi);
            return;
        }
    }
    st.radiance = vec4<f32>(radiance, 0.0);
    st.info.w = rng.state;
    paths[pi] = st;
    // Only the MIS quantities: other invocations read the slot's stored light vertex count
    // (z) for the light vertex cache.
    path_mis[pi].x = mq.x;
    path_mis[pi].y = mq.y;
}

//! GPU ray casting on lavapipe against a brute-force f64 CPU reference, watertightness, and
//! self-intersection of spawned rays.

use glam::Vec3;
use rayon::prelude::*;
use veach::gpu::layout::{GpuHit, GpuRay, NO_HIT};
use veach::gpu::{RayCaster, SceneBuffers};
use veach::scene::procedural::{quad, uv_sphere};
use veach::{Material, Scene};
use veach_tests::{Pcg, brute_force_closest, gpu, is_lavapipe};

fn scene_of(meshes: &[(Vec<Vec3>, Vec<[u32; 3]>)]) -> Scene {
    let mut s = Scene::new();
    let m = s.add_material(Material::diffuse(Vec3::splat(0.5)));
    for (p, t) in meshes {
        s.add_mesh(p, &[], t, m).unwrap();
    }
    s
}

fn sphere(center: Vec3, r: f32, rings: u32, segs: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let (p, _, t) = uv_sphere(center, r, rings, segs);
    (p, t)
}

/// A soup of random, well-shaped triangles (no slivers, whose f32 edge tests are
/// ill-conditioned by construction) of sizes 0.02 s … 0.2 s in the box [c - s, c + s].
fn soup(rng: &mut Pcg, n: usize, c: Vec3, s: f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p = Vec::new();
    let mut t = Vec::new();
    for i in 0..n {
        let a = c + rng.in_box(Vec3::splat(-s), Vec3::splat(s));
        let size = s * rng.range(0.02, 0.2);
        let normal = rng.sphere();
        let e1 = normal.any_orthonormal_vector();
        let e2 = normal.cross(e1);
        let phase = rng.range(0.0, std::f32::consts::TAU);
        for k in 0..3 {
            let ang = phase + k as f32 * std::f32::consts::TAU / 3.0 + rng.range(-0.4, 0.4);
            p.push(a + (e1 * ang.cos() + e2 * ang.sin()) * size);
        }
        let b = 3 * i as u32;
        t.push([b, b + 1, b + 2]);
    }
    (p, t)
}

/// Rays: half from random points in an enlarged bounding box in random directions, half from
/// outside aimed at random points on random triangles (so most of them hit).
fn random_rays(rng: &mut Pcg, scene: &Scene, n: usize) -> Vec<GpuRay> {
    let (lo, hi) = scene.bounds().unwrap();
    let ext = hi - lo;
    (0..n)
        .map(|i| {
            let o = rng.in_box(lo - ext * 0.5, hi + ext * 0.5);
            let d = if i % 2 == 0 {
                rng.sphere()
            } else {
                let [a, b, c] = scene.triangle_positions(rng.below(scene.triangles.len()));
                let (u, v) = (rng.f32(), rng.f32());
                let (u, v) = if u + v > 1.0 {
                    (1.0 - u, 1.0 - v)
                } else {
                    (u, v)
                };
                (a + (b - a) * u + (c - a) * v - o).normalize()
            };
            GpuRay::new(o, d, 0.0, f32::MAX)
        })
        .collect()
}

/// The tolerance on t: 1e-5 relative, plus the f32 rounding of the sheared vertex coordinates
/// (about 4 ULP of their magnitude L, the vertices' distance from the ray origin) amplified by
/// the conditioning of t at grazing incidence, 1 / cos²θ (the hit point slides along the ray
/// as the projected triangle shrinks). At normal incidence this is 1e-5 · t + 5e-7 · L.
fn t_tolerance(scene: &Scene, prim: u32, o: Vec3, d: Vec3, t: f64) -> f64 {
    let tri = scene.triangle_positions(prim as usize);
    let ng = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
    let cos = f64::from(ng.dot(d.normalize()).abs()).max(1e-6);
    let l = tri
        .iter()
        .map(|v| f64::from((*v - o).length()))
        .fold(0.0, f64::max);
    1e-5 * t + 5e-7 * l / (cos * cos)
}

fn compare_with_brute_force(name: &str, scene: &Scene, rays: &[GpuRay]) {
    let ctx = gpu();
    let buffers = SceneBuffers::new(ctx, scene).unwrap();
    let caster = RayCaster::new(ctx).unwrap();
    let gpu_hits = caster.closest(&buffers, rays).unwrap();
    compare_hits_with_brute_force(name, scene, rays, &gpu_hits);
}

/// Checks the closest hits `gpu_hits` of `rays` against the CPU's brute force.
fn compare_hits_with_brute_force(name: &str, scene: &Scene, rays: &[GpuRay], gpu_hits: &[GpuHit]) {
    let results: Vec<Result<(), String>> = rays
        .par_iter()
        .zip(gpu_hits)
        .map(|(r, g)| {
            let o = Vec3::from_slice(&r.origin[..3]);
            let d = Vec3::from_slice(&r.direction[..3]);
            let cpu = brute_force_closest(scene, o, d, r.direction[3]);
            match (cpu, g.prim) {
                (None, NO_HIT) => Ok(()),
                (Some(c), p) if p == c.prim => {
                    let err = (f64::from(g.t) - c.t).abs();
                    let tol = t_tolerance(scene, p, o, d, c.t);
                    if err <= tol {
                        Ok(())
                    } else {
                        Err(format!(
                            "t {} vs CPU {} (rel {:e}, tolerance {:e})",
                            g.t,
                            c.t,
                            err / c.t,
                            tol / c.t
                        ))
                    }
                }
                // A different triangle is fine only at a tie (a shared edge or vertex).
                (Some(c), p) if p != NO_HIT => {
                    let other = veach_tests::intersect_f64(
                        o.as_dvec3(),
                        d.as_dvec3(),
                        scene.triangle_positions(p as usize),
                    );
                    match other {
                        Some((t, _))
                            if (t - c.t).abs() <= t_tolerance(scene, p, o, d, c.t)
                                && (f64::from(g.t) - c.t).abs()
                                    <= t_tolerance(scene, p, o, d, c.t) =>
                        {
                            Ok(())
                        }
                        _ if c.margin < 1e-6 => Err("edge".into()),
                        _ => Err(format!("GPU hit {p} at {}, CPU {} at {}", g.t, c.prim, c.t)),
                    }
                }
                (Some(c), _) if c.margin < 1e-6 => Err("edge".into()),
                (Some(c), _) => Err(format!(
                    "GPU missed; CPU hit {} at {} (margin {:e})",
                    c.prim, c.t, c.margin
                )),
                (None, p) => {
                    // The GPU may hit where f64 just misses at an edge.
                    let other = veach_tests::intersect_f64(
                        o.as_dvec3(),
                        d.as_dvec3(),
                        scene.triangle_positions(p as usize),
                    );
                    if other.is_none() {
                        Err("edge".into())
                    } else {
                        Err(format!("GPU hit {p}, CPU none"))
                    }
                }
            }
        })
        .collect();
    let edge = results
        .iter()
        .filter(|r| matches!(r, Err(e) if e == "edge"))
        .count();
    let wrong: Vec<&String> = results
        .iter()
        .filter_map(|r| r.as_ref().err())
        .filter(|e| *e != "edge")
        .collect();
    let hits = gpu_hits.iter().filter(|h| h.prim != NO_HIT).count();
    eprintln!(
        "{name}: {} rays, {hits} hits, {edge} edge-grazing disagreements, {} wrong",
        rays.len(),
        wrong.len()
    );
    assert!(
        wrong.is_empty(),
        "{name}: {} of {} rays disagree with the CPU, e.g. {:?}",
        wrong.len(),
        rays.len(),
        &wrong[..wrong.len().min(5)]
    );
    // Rays grazing an edge within 1e-6 in barycentrics: at most 1 in 10^4.
    assert!(
        edge * 10_000 <= rays.len(),
        "{name}: {edge} edge disagreements"
    );
    assert!(
        hits * 3 >= rays.len(),
        "{name}: too few hits ({hits}) for a meaningful test"
    );
}

#[test]
fn closest_hit_matches_brute_force_on_a_tessellated_sphere() {
    let mut rng = Pcg::new(1);
    let scene = scene_of(&[sphere(Vec3::new(0.1, -0.2, 0.3), 1.0, 40, 64)]);
    let rays = random_rays(&mut rng, &scene, 35_000);
    compare_with_brute_force("sphere", &scene, &rays);
}

#[test]
fn closest_hit_matches_brute_force_on_a_random_triangle_soup() {
    let mut rng = Pcg::new(2);
    let mesh = soup(&mut rng, 3000, Vec3::ZERO, 1.0);
    let scene = scene_of(&[mesh]);
    let rays = random_rays(&mut rng, &scene, 35_000);
    compare_with_brute_force("soup", &scene, &rays);
}

/// Triangles spiralling in to the x axis at geometrically shrinking distances (0.9^k, no
/// smaller than f32 resolves at the rays' distances), so that splits peel them off a few at a
/// time: a 4-wide tree of depth 8 over 60 triangles. A third of the rays run along the axis
/// through the whole spiral, entering boxes at every level and missing most triangles, so
/// the traversal stack fills up. Its size is set per scene from the tree's depth
/// (`bvh::shader_stack_size`; the bound itself is checked on the tree's worst case in
/// `bvh`); with a third of the levels, 35 of these rays came back wrong.
#[test]
fn closest_hit_matches_brute_force_on_a_deep_tree() {
    let mut rng = Pcg::new(13);
    let (mut p, mut t) = (Vec::new(), Vec::new());
    for k in 0..60u32 {
        let s = 0.9f32.powi(k as i32);
        let ang = k as f32 * 2.4;
        let c = Vec3::new(s, 0.5 * s * ang.cos(), 0.5 * s * ang.sin());
        let normal = rng.sphere();
        let e1 = normal.any_orthonormal_vector();
        let e2 = normal.cross(e1);
        for j in 0..3 {
            let a = j as f32 * std::f32::consts::TAU / 3.0;
            p.push(c + (e1 * a.cos() + e2 * a.sin()) * (0.2 * s));
        }
        t.push([3 * k, 3 * k + 1, 3 * k + 2]);
    }
    let scene = scene_of(&[(p, t)]);
    let depth = veach::bvh::Bvh::build(&scene.positions, &scene.triangles)
        .stats
        .depth;
    let size = veach::bvh::shader_stack_size(depth) as usize;
    assert!(
        depth >= 8 && size < veach::bvh::STACK_ENTRIES + 7,
        "depth {depth}, stack {size}"
    );
    let mut rays = random_rays(&mut rng, &scene, 20_000);
    for i in 0..10_000 {
        let off = Vec3::new(0.0, rng.range(-0.02, 0.02), rng.range(-0.02, 0.02));
        let (o, d) = if i % 2 == 0 {
            (Vec3::new(2.0, 0.0, 0.0) + off, Vec3::NEG_X)
        } else {
            (Vec3::new(-1.0, 0.0, 0.0) + off, Vec3::X)
        };
        rays.push(GpuRay::new(o, (d + off * 0.1).normalize(), 0.0, f32::MAX));
    }
    compare_with_brute_force("deep tree", &scene, &rays);
}

/// A BVH of fewer texels than one texture row (8192): a single row of exactly its texels.
#[test]
fn closest_hit_matches_brute_force_on_a_small_soup_in_one_texture_row() {
    let mut rng = Pcg::new(12);
    let mesh = soup(&mut rng, 800, Vec3::ZERO, 1.0);
    let scene = scene_of(&[mesh]);
    let texels = veach::gpu::scene_buffers::bvh_texels(&veach::bvh::Bvh::build(
        &scene.positions,
        &scene.triangles,
    ))
    .len();
    assert!(
        texels < veach::gpu::scene_buffers::TEXEL_ROW as usize,
        "{texels}"
    );
    let rays = random_rays(&mut rng, &scene, 35_000);
    compare_with_brute_force("small soup", &scene, &rays);
}

/// The textbook kernel that `veach bench` measures the traversal against
/// (`bench_reference_closest.wgsl`) is itself correct, so that the speed-up it reports is
/// over a working traversal.
#[test]
fn the_benchmark_reference_kernel_matches_brute_force() {
    let mut rng = Pcg::new(21);
    let mesh = soup(&mut rng, 3000, Vec3::ZERO, 1.0);
    let scene = scene_of(&[mesh]);
    let rays = random_rays(&mut rng, &scene, 20_000);
    let bvh = veach::bvh::Bvh::build_with_binary_tree(&scene.positions, &scene.triangles);
    let reference = veach::gpu::ReferenceCaster::new(gpu(), &bvh).unwrap();
    let hits = reference.closest(&rays).unwrap();
    compare_hits_with_brute_force("reference kernel", &scene, &rays, &hits);
}

#[test]
fn closest_hit_matches_brute_force_a_million_units_from_the_origin() {
    let mut rng = Pcg::new(3);
    let c = Vec3::new(1.0e6, -1.0e6, 1.0e6);
    let mut meshes = vec![sphere(c, 1000.0, 24, 48)];
    meshes.push(soup(
        &mut rng,
        1500,
        c + Vec3::new(0.0, 0.0, 2500.0),
        1000.0,
    ));
    let scene = scene_of(&meshes);
    let rays = random_rays(&mut rng, &scene, 35_000);
    compare_with_brute_force("offset 1e6", &scene, &rays);
}

#[test]
fn any_hit_agrees_with_closest_hit() {
    let ctx = gpu();
    let mut rng = Pcg::new(4);
    let scene = scene_of(&[
        sphere(Vec3::ZERO, 1.0, 20, 40),
        soup(&mut rng, 1000, Vec3::X, 1.0),
    ]);
    let buffers = SceneBuffers::new(ctx, &scene).unwrap();
    let caster = RayCaster::new(ctx).unwrap();
    // Finite t_max so that some rays stop short of their hit. More rays than invocations
    // (not a multiple of them), so that both persistent casts refill their invocations: a
    // lane's state left over from one ray (a blocked flag, a stack) would change the next
    // ray's answer.
    let n = 2 * veach::gpu::raycast::CAST_PERSISTENT as usize + 20_000;
    assert!(veach::gpu::raycast::persistent_invocations(ctx, n as u32) < n as u32 / 2);
    let rays: Vec<GpuRay> = random_rays(&mut rng, &scene, n)
        .into_iter()
        .map(|mut r| {
            r.direction[3] = rng.range(0.0, 3.0);
            r
        })
        .collect();
    let closest = caster.closest(&buffers, &rays).unwrap();
    let any = caster.any(&buffers, &rays).unwrap();
    let disagree = closest
        .iter()
        .zip(&any)
        .filter(|(c, a)| (c.prim != NO_HIT) != **a)
        .count();
    assert_eq!(
        disagree, 0,
        "any-hit and closest-hit disagree on {disagree} rays"
    );
    let blocked = any.iter().filter(|&&a| a).count();
    assert!(
        blocked > n / 20 && blocked < n - n / 20,
        "{blocked} of {n} blocked"
    );
}

/// Rays from random points inside a closed sphere aimed exactly at its vertices and at points
/// on its edges never escape.
#[test]
fn rays_aimed_at_vertices_and_edges_never_escape_a_closed_sphere() {
    let ctx = gpu();
    let mut rng = Pcg::new(5);
    let (p, t) = sphere(Vec3::new(0.3, 0.1, -0.2), 1.0, 48, 96);
    let scene = scene_of(&[(p.clone(), t.clone())]);
    let buffers = SceneBuffers::new(ctx, &scene).unwrap();
    let caster = RayCaster::new(ctx).unwrap();
    let n = 120_000;
    let rays: Vec<GpuRay> = (0..n)
        .map(|i| {
            let o = Vec3::new(0.3, 0.1, -0.2) + rng.sphere() * rng.range(0.0, 0.9);
            let target = if i % 2 == 0 {
                p[rng.below(p.len())]
            } else {
                let tri = t[rng.below(t.len())];
                let k = rng.below(3);
                let (a, b) = (p[tri[k] as usize], p[tri[(k + 1) % 3] as usize]);
                a + (b - a) * rng.f32()
            };
            GpuRay::new(o, target - o, 0.0, f32::MAX)
        })
        .collect();
    let hits = caster.closest(&buffers, &rays).unwrap();
    let escaped = hits.iter().filter(|h| h.prim == NO_HIT).count();
    assert_eq!(
        escaped, 0,
        "{escaped} of {n} rays escaped the closed sphere"
    );
    // n exceeds the invocations, so invocations cast several rays each: every ray's hit must
    // be its own (an unwritten hit reads t = 0), on the sphere within its tessellation error
    // (1 − cos(π/48) ≈ 0.002).
    let c = Vec3::new(0.3, 0.1, -0.2);
    let off = rays
        .iter()
        .zip(&hits)
        .filter(|(r, h)| {
            let o = Vec3::from_slice(&r.origin[..3]);
            let d = Vec3::from_slice(&r.direction[..3]);
            !(h.t > 0.0 && ((o + d * h.t - c).length() - 1.0).abs() < 0.01)
        })
        .count();
    assert!(veach::gpu::raycast::persistent_invocations(ctx, n as u32) < n as u32 / 2);
    assert_eq!(off, 0, "{off} of {n} hits are not on the sphere");
    let occluded = caster.any(&buffers, &rays).unwrap();
    let escaped_any = occluded.iter().filter(|&&o| !o).count();
    assert_eq!(escaped_any, 0, "{escaped_any} of {n} any-hit rays escaped");
}

/// Rays spawned from hit points (offset by `offset_ray_origin`) never hit the surface they
/// leave: planes and spheres at scales 1e-4 … 1e4, near and far from the origin, leaving to
/// both sides. 2 × 10^6 spawned rays in all.
#[test]
fn spawned_rays_never_self_intersect_at_scales_from_1e_minus_4_to_1e4() {
    let ctx = gpu();
    let caster = RayCaster::new(ctx).unwrap();
    let mut rng = Pcg::new(6);
    let mut total = 0usize;
    for &scale in &[1e-4f32, 1e-2, 1.0, 1e2, 1e4] {
        for &offset in &[0.0f32, 37.0] {
            let c = Vec3::new(0.7, -0.4, 0.2) * scale * offset;
            // A tilted plane (one quad), and a sphere.
            let u = Vec3::new(1.0, 0.3, -0.2).normalize() * scale;
            let v = u.cross(Vec3::new(0.1, 1.0, 0.4)).normalize() * scale;
            let plane = quad(c, u, v);
            let ball = sphere(c, scale, 24, 48);
            for (shape, convex) in [(plane, false), (ball, true)] {
                let scene = scene_of(&[shape]);
                let buffers = SceneBuffers::new(ctx, &scene).unwrap();
                let n = 100_000;
                let mut pairs = Vec::with_capacity(2 * n);
                let mut spawn_dirs = Vec::with_capacity(n);
                for _ in 0..n {
                    let tri = scene.triangle_positions(rng.below(scene.triangles.len()));
                    let (a, b) = (rng.f32(), rng.f32());
                    let (a, b) = if a + b > 1.0 {
                        (1.0 - a, 1.0 - b)
                    } else {
                        (a, b)
                    };
                    let target = tri[0] + (tri[1] - tri[0]) * a + (tri[2] - tri[0]) * b;
                    let ng = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
                    let side = if rng.f32() < 0.5 { 1.0 } else { -1.0 };
                    let o = target + (ng * side + rng.sphere() * 0.9).normalize() * scale * 3.0;
                    // Leave to either side: the spawned direction's side decides.
                    let mut w = rng.sphere();
                    if rng.f32() < 0.5 {
                        w = -w;
                    }
                    spawn_dirs.push(w);
                    pairs.push(GpuRay::new(o, target - o, 0.0, f32::MAX));
                    pairs.push(GpuRay::new(Vec3::ZERO, w, 0.0, f32::MAX));
                }
                let res = caster.spawn(&buffers, &pairs).unwrap();
                let mut self_hits = 0;
                let mut primary_hits = 0;
                for (k, [h0, h1]) in res.iter().enumerate() {
                    if h0.prim == NO_HIT {
                        continue;
                    }
                    primary_hits += 1;
                    // The side is decided by the normal of the triangle actually hit.
                    let tri = scene.triangle_positions(h0.prim as usize);
                    let ng = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
                    let outward = spawn_dirs[k].dot(ng) > 0.0;
                    let bad = if !convex || outward {
                        h1.prim != NO_HIT // nothing else to hit on that side
                    } else {
                        h1.prim == h0.prim // inside a sphere: only its own triangle is wrong
                    };
                    self_hits += usize::from(bad);
                }
                total += primary_hits;
                assert!(
                    primary_hits * 10 >= n * 9,
                    "scale {scale}: only {primary_hits} primary hits"
                );
                assert_eq!(
                    self_hits, 0,
                    "scale {scale} offset {offset} convex {convex}: {self_hits} self-intersections of {primary_hits}"
                );
            }
        }
    }
    assert!(total >= 1_000_000, "{total} spawned rays");
}

/// Scenes whose BVH is a single leaf (an empty second child slot) and an empty scene trace
/// correctly and terminate (an empty slot once sent traversal back to the root until the
/// loop bound stopped it).
#[test]
fn single_leaf_and_empty_bvhs_terminate_with_correct_hits() {
    let ctx = gpu();
    let caster = RayCaster::new(ctx).unwrap();
    let mut rng = Pcg::new(8);
    let (p, t) = quad(Vec3::ZERO, Vec3::X, Vec3::Y);
    let scene = scene_of(&[(p, t)]);
    let buffers = SceneBuffers::new(ctx, &scene).unwrap();
    assert_eq!(buffers.bvh_stats.nodes, 1);
    let rays: Vec<GpuRay> = (0..50_000)
        .map(|_| {
            let o = rng.in_box(Vec3::new(-2.0, -2.0, 0.5), Vec3::new(2.0, 2.0, 2.0));
            let target = rng.in_box(Vec3::new(-1.5, -1.5, 0.0), Vec3::new(1.5, 1.5, 0.0));
            GpuRay::new(o, target - o, 0.0, f32::MAX)
        })
        .collect();
    let start = std::time::Instant::now();
    let hits = caster.closest(&buffers, &rays).unwrap();
    let any = caster.any(&buffers, &rays).unwrap();
    for (r, (h, a)) in rays.iter().zip(hits.iter().zip(&any)) {
        let d = Vec3::from_slice(&r.direction[..3]);
        let o = Vec3::from_slice(&r.origin[..3]);
        let q = o + d * (-o.z / d.z);
        let inside = q.x.abs() < 1.0 && q.y.abs() < 1.0;
        let edge = (q.x.abs() - 1.0).abs() < 1e-4 || (q.y.abs() - 1.0).abs() < 1e-4;
        if !edge {
            assert_eq!(h.prim != NO_HIT, inside, "ray {r:?}");
            assert_eq!(*a, inside);
        }
    }
    // 10^5 rays against 2 triangles take well under a second on lavapipe, alone; the bound is
    // for a traversal that loops until lavapipe's loop budget ends it (minutes), with room for
    // the other tests sharing the 2 cores (5 s was exceeded that way).
    assert!(
        start.elapsed().as_secs_f64() < 60.0,
        "{:?}",
        start.elapsed()
    );
    let empty = Scene::new();
    let buffers = SceneBuffers::new(ctx, &empty).unwrap();
    let hits = caster.closest(&buffers, &rays[..1000]).unwrap();
    assert!(hits.iter().all(|h| h.prim == NO_HIT));
}

/// Traversal loops end by subgroup where the adapter has subgroups (lanes that are done step
/// on in place) and lane by lane where it has not (converge.wgsl): both give the same hits,
/// bit for bit, for closest and any hit, on lavapipe, which has subgroups.
#[test]
fn traversal_with_and_without_subgroups_gives_the_same_hits() {
    let ctx = gpu();
    if !ctx.features.contains(wgpu::Features::SUBGROUP) {
        eprintln!("the adapter has no subgroups: only the lane-by-lane variant runs");
        return;
    }
    let mut plain = ctx.clone();
    plain.features.remove(wgpu::Features::SUBGROUP);
    let mut rng = Pcg::new(21);
    let mesh = soup(&mut rng, 3000, Vec3::ZERO, 1.0);
    let scene = scene_of(&[mesh]);
    let buffers = SceneBuffers::new(ctx, &scene).unwrap();
    let rays = random_rays(&mut rng, &scene, 50_000);
    let (a, b) = (
        RayCaster::new(ctx).unwrap(),
        RayCaster::new(&plain).unwrap(),
    );
    let (ha, hb) = (
        a.closest(&buffers, &rays).unwrap(),
        b.closest(&buffers, &rays).unwrap(),
    );
    let bits = |h: &GpuHit| (h.t.to_bits(), h.prim, h.b1.to_bits(), h.b2.to_bits());
    let differ = ha
        .iter()
        .zip(&hb)
        .filter(|(x, y)| bits(x) != bits(y))
        .count();
    assert_eq!(differ, 0, "{differ} of {} closest hits differ", rays.len());
    assert!(ha.iter().filter(|h| h.prim != NO_HIT).count() > rays.len() / 10);
    let (oa, ob) = (
        a.any(&buffers, &rays).unwrap(),
        b.any(&buffers, &rays).unwrap(),
    );
    assert_eq!(oa, ob);
}

/// lavapipe ends a shader invocation's loops once they have run 65535 iterations together,
/// silently. Rays that cross the boxes of 70 000 copies of one triangle but miss it need
/// more traversal steps than that: the batch cast fails with `Error::LoopLimit` there
/// (closest and any hit) instead of returning hits it never wrote; on an adapter without
/// the limit every ray misses.
#[test]
fn casts_beyond_the_drivers_loop_limit_fail_instead_of_returning_unwritten_hits() {
    const COPIES: u32 = 70_000;
    let tri = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0)];
    let p: Vec<Vec3> = (0..COPIES).flat_map(|_| tri).collect();
    let t: Vec<[u32; 3]> = (0..COPIES).map(|c| [3 * c, 3 * c + 1, 3 * c + 2]).collect();
    let scene = scene_of(&[(p, t)]);
    let buffers = SceneBuffers::new(gpu(), &scene).unwrap();
    // Through the triangle's box at (0.1, 0.9), above its diagonal: a miss of every copy.
    let rays: Vec<GpuRay> = (0..16)
        .map(|i| {
            let o = Vec3::new(0.1 + 0.001 * i as f32, 0.9, 1.0);
            GpuRay::new(o, -Vec3::Z, 0.0, f32::MAX)
        })
        .collect();
    let caster = RayCaster::new(gpu()).unwrap();
    let lavapipe = is_lavapipe();
    let closest = caster.closest(&buffers, &rays);
    let any = caster.any(&buffers, &rays);
    if lavapipe {
        assert!(
            matches!(closest, Err(veach::Error::LoopLimit { .. })),
            "{closest:?}"
        );
        assert!(
            matches!(any, Err(veach::Error::LoopLimit { .. })),
            "{any:?}"
        );
    } else {
        assert!(closest.unwrap().iter().all(|h| h.prim == NO_HIT));
        assert!(any.unwrap().iter().all(|&blocked| !blocked));
    }
}

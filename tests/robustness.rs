//! Robustness on lavapipe: GPU limits respected with typed errors, device loss returned as an
//! error with the renderer rebuildable afterwards, cancellation from another thread, and a
//! scene built to provoke NaN/Inf that never reaches the film.

use glam::Vec3;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use veach::scene::procedural::{quad, sphere_field, uv_sphere};
use veach::{
    Camera, Error, GpuContext, Material, Method, PunctualLight, RenderConfig, Renderer, Scene,
};
use veach_tests::{gpu, is_lavapipe};

fn lit_sphere_field(triangles: usize) -> Scene {
    let mut scene = Scene::new();
    let m = scene.add_material(Material::diffuse(Vec3::splat(0.5)));
    let (p, t) = sphere_field(triangles);
    scene.add_mesh(&p, &[], &t, m).unwrap();
    scene.add_light(PunctualLight::Point {
        position: Vec3::new(0.0, 5.0, 5.0),
        intensity: Vec3::splat(10.0),
    });
    scene
}

/// GPU limits are respected up front. The BVH lives in a texture: a scene whose BVH exceeds
/// `max_storage_buffer_binding_size` renders exactly as with the full limit, and one whose
/// BVH needs more texture rows than `max_texture_dimension_2d` fails with an error naming
/// that limit; so does a film too large for the binding limit, and paths in flight are
/// bounded by it. (The adapter's limits are lowered in a copy of the context, so that small
/// scenes exceed them without allocating hundreds of MiB in CI.)
#[test]
fn scenes_beyond_the_adapter_limits_render_or_fail_up_front_naming_the_limit() {
    let mut ctx = gpu().clone();
    ctx.limits.max_storage_buffer_binding_size = 1 << 20;
    // 30k triangles: a BVH texture of 2.3 MB, more than a 1 MiB binding.
    let scene = lit_sphere_field(30_000);
    let cfg = RenderConfig {
        width: 48,
        height: 48,
        spp: 2,
        method: Method::Bpt,
        // The same sub-passes for both: the lowered limit alone would allow only 1310 paths
        // in flight, and the light vertex cache draws from each sub-pass's light subpaths.
        max_paths_in_flight: Some(1024),
        ..Default::default()
    };
    let limited = Renderer::new(&ctx, &scene).unwrap();
    let texture = &limited.scene_buffers().bvh;
    let texture_bytes = u64::from(texture.width()) * u64::from(texture.height()) * 16;
    assert!(texture_bytes > 1 << 20, "{texture_bytes} bytes");
    let full = Renderer::new(gpu(), &scene).unwrap();
    let a = limited.render(&cfg).unwrap().film.mean;
    let b = full.render(&cfg).unwrap().film.mean;
    assert!(a.mean() > 0.0);
    assert_eq!(
        a.pixels, b.pixels,
        "the scene renders differently under the lower limit"
    );
    // Texture rows: 6000 texels per dimension hold the BVH of a smallest sphere field (4733
    // texels) in one row, not a 2000-triangle one's (over 8192 texels, in rows of 8192).
    let mut small_textures = gpu().clone();
    small_textures.limits.max_texture_dimension_2d = 6000;
    Renderer::new(&small_textures, &lit_sphere_field(100)).unwrap();
    match Renderer::new(&small_textures, &lit_sphere_field(2_000)) {
        Err(e @ Error::LimitExceeded { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("max_texture_dimension_2d"), "{msg}");
        }
        Err(e) => panic!("expected LimitExceeded, got {e}"),
        Ok(_) => panic!("a BVH in rows of 8192 texels passed a 6000-texel limit"),
    }
    // A scene that fits, and an image whose film does not.
    let small = lit_sphere_field(2_000);
    let r = Renderer::new(&ctx, &small).unwrap();
    let err = r
        .render(&RenderConfig {
            width: 512,
            height: 512,
            spp: 1,
            ..Default::default()
        })
        .expect_err("a 13 MiB film passed a 1 MiB binding limit");
    assert!(matches!(err, Error::LimitExceeded { .. }), "{err}");
    // Paths in flight are bounded by the limit too: a fitting image (its fixed-point sums
    // 64 bytes per pixel) renders in several submissions.
    let out = r
        .render(&RenderConfig {
            width: 128,
            height: 128,
            spp: 1,
            method: Method::Bpt,
            ..Default::default()
        })
        .unwrap();
    assert!(
        out.stats.paths_in_flight < 128 * 128,
        "{}",
        out.stats.paths_in_flight
    );
    assert_eq!(out.film.mean.non_finite_pixels(), 0);
    assert!(out.film.mean.mean() > 0.0);
}

/// Device loss (`Device::destroy`) comes back from the render call as a `veach::Error`, not a
/// panic, and a new context and renderer work afterwards.
#[test]
fn device_loss_is_an_error_and_the_renderer_can_be_rebuilt() {
    let scene = lit_sphere_field(2_000);
    let cfg = RenderConfig {
        width: 32,
        height: 32,
        spp: 2,
        ..Default::default()
    };
    let ctx = GpuContext::new().unwrap();
    let r = Renderer::new(&ctx, &scene).unwrap();
    r.render(&cfg).unwrap();
    ctx.device.destroy();
    let err = r.render(&cfg).expect_err("rendering on a destroyed device");
    assert!(
        matches!(err, Error::DeviceLost(_) | Error::Gpu(_)),
        "device loss gave {err:?}"
    );
    drop(r);
    let ctx = GpuContext::new().unwrap();
    let r = Renderer::new(&ctx, &scene).unwrap();
    assert!(r.render(&cfg).unwrap().film.mean.mean() > 0.0);
}

/// Out of GPU memory comes back as `Error::OutOfMemory` from the call that allocates, before
/// anything is allocated, and the same renderer renders once memory is available. Lavapipe
/// cannot be driven out of memory for real (it reports a 2 GiB heap but overcommits host
/// memory: 40 buffers of 512 MiB were created without an error), so the test uses the
/// context's memory budget, the same path an embedding application uses to cap the renderer;
/// a driver's own out-of-memory error is mapped to the same variant by the error scopes of
/// `GpuContext::scoped`.
#[test]
fn running_out_of_gpu_memory_is_a_typed_error_and_the_renderer_recovers() {
    let scene = lit_sphere_field(2_000);
    let cfg = RenderConfig {
        width: 64,
        height: 64,
        spp: 2,
        ..Default::default()
    };
    let ctx = GpuContext::new().unwrap();
    let scene_bytes = {
        let _r = Renderer::new(&ctx, &scene).unwrap();
        ctx.memory_in_use()
    };
    assert!(scene_bytes > 100_000, "the scene holds {scene_bytes} bytes");
    assert_eq!(
        ctx.memory_in_use(),
        0,
        "dropping the renderer returns its memory"
    );

    // Too little for the scene: the renderer is refused.
    ctx.set_memory_budget(Some(scene_bytes / 2));
    match Renderer::new(&ctx, &scene) {
        Err(Error::OutOfMemory(m)) => {
            assert!(m.contains("scene") && m.contains("budget"), "{m}")
        }
        other => panic!("expected OutOfMemory, got {:?}", other.err()),
    }
    assert_eq!(ctx.memory_in_use(), 0);

    // Enough for the scene, not for the film and the path state: the render is refused and
    // leaves the renderer as it was.
    ctx.set_memory_budget(Some(scene_bytes + 4096));
    let r = Renderer::new(&ctx, &scene).unwrap();
    match r.render(&cfg) {
        Err(Error::OutOfMemory(m)) => assert!(m.contains("budget"), "{m}"),
        other => panic!("expected OutOfMemory, got {:?}", other.err()),
    }
    assert_eq!(
        ctx.memory_in_use(),
        scene_bytes,
        "a refused render holds nothing"
    );

    // Memory available again: the same renderer renders.
    ctx.set_memory_budget(None);
    let out = r.render(&cfg).unwrap();
    assert!(out.film.mean.mean() > 0.0);
    assert_eq!(ctx.memory_in_use(), scene_bytes);
    // The render reports what its path state held: at least a path's state, ray, hit and
    // two queue entries (64 + 32 + 16 + 8 bytes) per path in flight.
    let s = &out.stats;
    assert!(s.paths_in_flight > 0);
    assert!(
        s.path_state_bytes >= 120 * u64::from(s.paths_in_flight),
        "{s:?}"
    );
    // Room for the film but for only half the path state: the error names the knob that
    // bounds it, and a quarter of the paths in flight fit.
    ctx.set_memory_budget(Some(scene_bytes + s.film_bytes + s.path_state_bytes / 2));
    match r.render(&cfg) {
        Err(Error::OutOfMemory(m)) => assert!(m.contains("max_paths_in_flight"), "{m}"),
        other => panic!("expected OutOfMemory, got {:?}", other.err()),
    }
    let fewer = RenderConfig {
        max_paths_in_flight: Some(s.paths_in_flight / 4),
        ..cfg.clone()
    };
    assert!(r.render(&fewer).unwrap().film.mean.mean() > 0.0);
}

/// The thread-safety the embedding docs state, checked by the compiler.
#[test]
fn public_types_are_send_and_sync_as_documented() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<GpuContext>();
    send_sync::<Renderer>();
    send_sync::<Scene>();
    send_sync::<veach::CancelToken>();
    send_sync::<veach::RenderOutput>();
    send_sync::<veach::partial::PartialFilm>();
    send_sync::<veach::ProgressiveRender>();
}

/// A render can be cancelled from another thread: the progress callback sees the flag between
/// passes and the render returns promptly with what it has.
#[test]
fn a_render_is_cancelled_from_another_thread() {
    let scene = lit_sphere_field(2_000);
    let r = Renderer::new(gpu(), &scene).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let setter = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(300));
            stop.store(true, Ordering::Relaxed);
        })
    };
    let start = Instant::now();
    let out = r
        .render_with_progress(
            &RenderConfig {
                width: 64,
                height: 64,
                spp: 1_000_000,
                ..Default::default()
            },
            &mut |_| !stop.load(Ordering::Relaxed),
        )
        .unwrap();
    setter.join().unwrap();
    let took = start.elapsed();
    assert!(out.stats.cancelled);
    assert!(out.film.samples >= 1 && out.film.samples < 1_000_000);
    assert!(out.film.mean.mean() > 0.0);
    // One pass of 64×64 takes milliseconds; "promptly" leaves a wide margin for CI.
    assert!(took < Duration::from_secs(20), "cancelling took {took:?}");
}

/// A scene built to provoke NaN and Inf: a zero-roughness (delta) metal and a zero-roughness
/// glass seen at grazing angles, shading normals opposite to the geometric ones and of zero
/// length, a needle triangle, a light touching the floor (d → 0 connections) and a point light
/// on a surface. No method lets a NaN/Inf reach the film; screened samples are counted.
#[test]
fn a_scene_built_to_provoke_nan_never_puts_one_on_the_film() {
    let mut scene = Scene::new();
    let floor = scene.add_material(Material::diffuse(Vec3::splat(0.6)));
    let mirror = scene.add_material(Material {
        metallic: 1.0,
        roughness: 0.0,
        ..Default::default()
    });
    let glass = scene.add_material(Material {
        metallic: 0.0,
        roughness: 0.0,
        transmission: 1.0,
        volume: true,
        ..Default::default()
    });
    let glossy = scene.add_material(Material {
        metallic: 0.0,
        roughness: 0.02,
        specular_factor: 1.0,
        ..Material::diffuse(Vec3::splat(0.3))
    });
    let lamp = scene.add_material(Material::emissive(Vec3::ZERO, Vec3::splat(50.0)));
    let (p, t) = quad(Vec3::ZERO, Vec3::X * 4.0, -Vec3::Z * 4.0);
    // Shading normals pointing into the floor.
    scene.add_mesh(&p, &[-Vec3::Y; 4], &t, floor).unwrap();
    let (p, t) = quad(Vec3::new(0.0, 0.001, -1.0), Vec3::X, -Vec3::Z * 0.5);
    // Zero-length shading normals on a glossy plate just above the floor.
    scene.add_mesh(&p, &[Vec3::ZERO; 4], &t, glossy).unwrap();
    let (p, n, t) = uv_sphere(Vec3::new(-1.0, 0.5, 0.0), 0.5, 12, 24);
    scene.add_mesh(&p, &n, &t, mirror).unwrap();
    let (p, n, t) = uv_sphere(Vec3::new(1.0, 0.5, 0.0), 0.5, 12, 24);
    scene.add_mesh(&p, &n, &t, glass).unwrap();
    // A needle triangle.
    scene
        .add_mesh(
            &[
                Vec3::new(0.0, 0.2, 1.0),
                Vec3::new(2.0, 0.2, 1.0),
                Vec3::new(2.0, 0.2 + 1e-6, 1.0),
            ],
            &[],
            &[[0, 1, 2]],
            glossy,
        )
        .unwrap();
    // An area light standing on the floor, and a point light on the floor.
    let (p, t) = quad(Vec3::new(0.0, 0.3, -2.0), Vec3::X * 0.5, Vec3::Y * 0.3);
    scene.add_mesh(&p, &[], &t, lamp).unwrap();
    scene.add_light(PunctualLight::Point {
        position: Vec3::new(0.5, 0.0, 0.5),
        intensity: Vec3::splat(5.0),
    });
    // The camera looks along the floor at a grazing angle.
    scene.camera = Camera::look_at(
        Vec3::new(0.0, 0.05, 3.5),
        Vec3::new(0.0, 0.3, 0.0),
        Vec3::Y,
        0.9,
    );
    let r = Renderer::new(gpu(), &scene).unwrap();
    use veach::LightVertices::{Cache, PerPath};
    for (method, light_vertices) in [
        (Method::Pt, Cache),
        (Method::Lt, Cache),
        (Method::Bpt, Cache),
        (Method::Bpt, PerPath),
        (Method::Vpl, Cache),
    ] {
        let out = r
            .render(&RenderConfig {
                method,
                width: 32,
                height: 32,
                spp: 16,
                max_depth: 8,
                vpl: veach::VplOptions {
                    count: 64,
                    clamp: None,
                    ..Default::default()
                },
                light_vertices,
                ..Default::default()
            })
            .unwrap();
        let name = if method == Method::Bpt {
            format!("{method} ({light_vertices} light vertices)")
        } else {
            method.to_string()
        };
        eprintln!(
            "{name}: {} NaN/Inf samples screened, image mean {:.4}",
            out.stats.nan_samples_discarded,
            out.film.mean.mean()
        );
        assert_eq!(out.film.mean.non_finite_pixels(), 0, "{name}");
        assert_eq!(out.film.variance.non_finite_pixels(), 0, "{name}");
        assert!(out.film.mean.mean() > 0.0, "{name}");
    }
}

/// Finite inputs can still overflow f32 on the GPU: a very bright lamp seen in a near-mirror
/// makes some contributions infinite. They are screened (counted in `nan_samples_discarded`) for the
/// path-radiance film (pt, vpl) and for splats (lt, bpt) alike, and the film stays finite. A
/// NaN or negative material is rejected up front.
#[test]
fn overflowing_contributions_are_screened_and_counted_and_nan_materials_rejected() {
    let mut scene = Scene::new();
    // A near-mirror metal floor: its GGX lobe peaks at D = 1 / (π α²) ≈ 3e7, so light sampling
    // of a lamp of radiance 1e34 near the mirror direction gives f · Le ≈ 3e41: Inf in f32.
    let floor = scene.add_material(Material {
        metallic: 1.0,
        roughness: 0.01,
        ..Default::default()
    });
    let lamp = scene.add_material(Material::emissive(Vec3::ZERO, Vec3::splat(1e34)));
    let (p, t) = quad(Vec3::ZERO, Vec3::X * 2.0, -Vec3::Z * 2.0);
    scene.add_mesh(&p, &[], &t, floor).unwrap();
    let (p, t) = quad(Vec3::new(0.0, 1.0, 0.0), Vec3::X * 0.3, Vec3::Z * 0.3);
    scene.add_mesh(&p, &[], &t, lamp).unwrap();
    scene.camera = Camera::look_at(Vec3::new(0.0, 1.5, 3.0), Vec3::ZERO, Vec3::Y, 0.8);
    let r = Renderer::new(gpu(), &scene).unwrap();
    for method in [Method::Pt, Method::Lt, Method::Bpt, Method::Vpl] {
        let out = r
            .render(&RenderConfig {
                method,
                width: 16,
                height: 16,
                spp: 4,
                max_depth: 4,
                vpl: veach::VplOptions {
                    count: 16,
                    clamp: None,
                    ..Default::default()
                },
                ..Default::default()
            })
            .unwrap();
        eprintln!("{method}: {} screened", out.stats.nan_samples_discarded);
        assert_eq!(out.film.mean.non_finite_pixels(), 0, "{method}");
        // Light sampling overflows at the mirror direction (pt, vpl: the path's radiance;
        // bpt: splats); light tracing's connections to the camera rarely land on the lobe's
        // peak, so it is only required to stay finite.
        if method != Method::Lt {
            assert!(
                out.stats.nan_samples_discarded > 0,
                "{method}: nothing screened"
            );
        }
    }
    let mut bad = Scene::new();
    let m = bad.add_material(Material::diffuse(Vec3::new(f32::NAN, 0.5, 0.5)));
    let (p, t) = quad(Vec3::ZERO, Vec3::X, Vec3::Z);
    bad.add_mesh(&p, &[], &t, m).unwrap();
    match Renderer::new(gpu(), &bad) {
        Err(e @ Error::InvalidScene { .. }) => assert!(e.to_string().contains("material 0"), "{e}"),
        Err(e) => panic!("expected InvalidScene, got {e}"),
        Ok(_) => panic!("a NaN material was accepted"),
    }
}

/// lavapipe ends a shader invocation's loops once they have run 65535 iterations together
/// (`LP_MAX_TGSI_LOOP_ITERATIONS`), silently. A scene whose rays need longer traversals —
/// 40 000 copies of one quad facing the camera, so that a primary ray tests all 80 000
/// triangles — fails with `Error::LoopLimit` there instead of returning an image with holes;
/// on an adapter without the limit it renders, and nothing was cut short.
#[test]
fn traversals_beyond_the_drivers_loop_limit_fail_instead_of_rendering_wrong() {
    const COPIES: u32 = 40_000;
    let mut scene = Scene::new();
    let m = scene.add_material(Material::diffuse(Vec3::splat(0.5)));
    let (p, t) = quad(Vec3::ZERO, Vec3::X, Vec3::Y);
    let positions: Vec<Vec3> = (0..COPIES).flat_map(|_| p.iter().copied()).collect();
    let n = p.len() as u32;
    let triangles: Vec<[u32; 3]> = (0..COPIES)
        .flat_map(|c| t.iter().map(move |tri| tri.map(|i| i + c * n)))
        .collect();
    scene.add_mesh(&positions, &[], &triangles, m).unwrap();
    scene.add_light(PunctualLight::Point {
        position: Vec3::new(0.0, 0.0, 2.0),
        intensity: Vec3::splat(4.0),
    });
    scene.camera = Camera::look_at(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, Vec3::Y, 0.2);
    let renderer = Renderer::new(gpu(), &scene).unwrap();
    let lavapipe = is_lavapipe();
    for method in [Method::Pt, Method::Lt, Method::Bpt, Method::Vpl] {
        let cfg = RenderConfig {
            width: 4,
            height: 4,
            spp: 1,
            max_depth: 2,
            method,
            vpl: veach::VplOptions {
                count: 16,
                ..Default::default()
            },
            ..Default::default()
        };
        match renderer.render(&cfg) {
            Err(Error::LoopLimit { loops }) => {
                assert!(
                    lavapipe,
                    "{method:?}: {loops} loops cut short on {:?}",
                    gpu().adapter_info
                );
                // pt: every primary ray; the others at least the light subpaths that reach
                // the quads (a point light's, in all directions: few of 16).
                let least = if method == Method::Pt { 16 } else { 1 };
                assert!(loops >= least, "{method:?}: {loops} counted");
            }
            Err(e) => panic!("{method:?}: {e}"),
            Ok(out) => {
                assert!(
                    !lavapipe,
                    "{method:?}: lavapipe traced rays of 80k steps without cutting one short"
                );
                assert_eq!(out.stats.traversals_cut_short, 0);
                assert!(out.film.mean.mean() > 0.0, "{method:?}");
            }
        }
    }
}

/// Textures count in the scene's memory: a 1024 × 1024 texture (4 MiB of RGBA8 in the shading
/// texture) on a one-quad scene is refused with `Error::OutOfMemory` under a budget the same
/// scene without it fits in, before anything is allocated; without the budget it renders, and
/// the stats report its bytes within the scene's.
#[test]
fn textures_count_against_the_memory_budget() {
    use veach::{Material, Texture, TextureRef, VertexAttributes};
    let scene = Scene::new();
    let mut m = Material::emissive(glam::Vec3::splat(0.5), glam::Vec3::ONE);
    m.double_sided = true;
    let plain = scene.clone();
    let mut textured = {
        let mut s = plain.clone();
        s.textures.push(Texture {
            name: "big".into(),
            width: 1024,
            height: 1024,
            texels: vec![[200, 100, 50, 255]; 1024 * 1024],
            format: "RGBA8".into(),
        });
        s
    };
    let quad = |s: &mut Scene, textured: bool| {
        let mut m = m.clone();
        if textured {
            m.textures.base_color = Some(TextureRef::new(0));
        }
        let id = s.add_material(m);
        let (p, t) = veach::scene::procedural::quad(
            glam::Vec3::new(0.0, 0.0, -2.0),
            glam::Vec3::X,
            glam::Vec3::Y,
        );
        let a = VertexAttributes {
            uv0: vec![
                glam::Vec2::ZERO,
                glam::Vec2::X,
                glam::Vec2::ONE,
                glam::Vec2::Y,
            ],
            ..Default::default()
        };
        s.add_mesh_with(&p, &[], &a, &t, id).unwrap();
    };
    let mut plain = plain;
    quad(&mut plain, false);
    quad(&mut textured, true);
    let ctx = GpuContext::new().unwrap();
    let plain_bytes = {
        let _r = Renderer::new(&ctx, &plain).unwrap();
        ctx.memory_in_use()
    };
    ctx.set_memory_budget(Some(plain_bytes + (1 << 20)));
    match Renderer::new(&ctx, &textured) {
        Err(Error::OutOfMemory(m)) => assert!(m.contains("scene") && m.contains("budget"), "{m}"),
        other => panic!("expected OutOfMemory, got {:?}", other.err()),
    }
    assert_eq!(ctx.memory_in_use(), 0);
    ctx.set_memory_budget(None);
    let r = Renderer::new(&ctx, &textured).unwrap();
    let out = r
        .render(&RenderConfig {
            width: 16,
            height: 16,
            spp: 1,
            ..Default::default()
        })
        .unwrap();
    assert_eq!(out.stats.texture_bytes, 4 << 20);
    assert!(out.stats.scene_bytes >= out.stats.texture_bytes + plain_bytes);
}

/// An application's device short of WebGPU's default limits (7 storage buffers per shader
/// stage) is refused by `GpuContext::from_device` with `Error::DeviceRequirements` naming the
/// limit short and the value needed; a device with exactly `veach::minimum_limits()`, which
/// are `wgpu::Limits::default()`, and no optional feature renders every method, with the
/// per-technique images and AOVs that bind the most, so the stated requirements are enough.
#[test]
fn from_device_names_missing_limits_and_the_minimum_limits_suffice() {
    assert_eq!(veach::minimum_limits(), wgpu::Limits::default());
    let (adapter, d, q) = application_device(wgpu::Limits {
        max_storage_buffers_per_shader_stage: 7,
        ..wgpu::Limits::default()
    });
    match GpuContext::from_device(d, q, adapter.get_info()) {
        Err(Error::DeviceRequirements(m)) => {
            assert!(
                m.contains("max_storage_buffers_per_shader_stage") && m.contains("needs 8"),
                "{m}"
            )
        }
        other => panic!("expected DeviceRequirements, got {:?}", other.err()),
    }
    let (_, d, q) = application_device(veach::minimum_limits());
    let ctx = GpuContext::from_device(d, q, adapter.get_info()).unwrap();
    let r = Renderer::new(&ctx, &veach_tests::cornell()).unwrap();
    for method in Method::ALL {
        let out = r
            .render(&RenderConfig {
                method,
                width: 16,
                height: 16,
                spp: 1,
                technique_depth: if method == Method::Bpt { 3 } else { 0 },
                aovs: method != Method::Lt,
                vpl: veach::VplOptions {
                    count: 16,
                    ..Default::default()
                },
                ..Default::default()
            })
            .unwrap_or_else(|e| panic!("{method}: {e}"));
        assert!(out.film.mean.mean() > 0.0, "{method}");
    }
}

/// A device of the test adapter with `limits`, as an application would create it.
fn application_device(limits: wgpu::Limits) -> (wgpu::Adapter, wgpu::Device, wgpu::Queue) {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::VULKAN;
    let instance = wgpu::Instance::new(desc);
    let adapter = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::VULKAN))
        .into_iter()
        .find(|a| a.get_info().name == gpu().adapter_info.name)
        .expect("the test adapter");
    let (d, q) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("application"),
        required_limits: limits,
        ..Default::default()
    }))
    .unwrap();
    (adapter, d, q)
}

/// The device stays the application's: with its own uncaptured-error handler installed and
/// two Veach contexts on the device, the application's own validation error reaches its
/// handler (once) and no render call of either context reports it; Veach's errors (an output
/// texture and buffer of another instance's device, a texture of a second device of the same
/// instance, a texture of the wrong format) come back from the call that made them as
/// `Error::IncompatibleResource`, and the application's handler never sees them.
#[test]
fn the_applications_device_keeps_its_error_handler() {
    let (adapter, device, queue) = application_device(
        wgpu::Limits::default().or_better_values_from(&veach::required_limits(&gpu_adapter())),
    );
    let seen = Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
    {
        let seen = seen.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            seen.lock().unwrap().push(e.to_string());
        }));
    }
    let a = GpuContext::from_device(device.clone(), queue.clone(), adapter.get_info()).unwrap();
    let b = GpuContext::from_device(device.clone(), queue.clone(), adapter.get_info()).unwrap();
    let scene = veach_tests::cornell();
    let (ra, rb) = (
        Renderer::new(&a, &scene).unwrap(),
        Renderer::new(&b, &scene).unwrap(),
    );
    let cfg = RenderConfig {
        width: 8,
        height: 8,
        spp: 1,
        ..Default::default()
    };
    // The application's own mistake: a buffer both mappable for reading and for writing.
    let _bad = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("application's invalid buffer"),
        size: 16,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::MAP_WRITE,
        mapped_at_creation: false,
    });
    ra.render(&cfg)
        .expect("context a does not report the application's error");
    rb.render(&cfg)
        .expect("context b does not report the application's error");
    assert_eq!(seen.lock().unwrap().len(), 1, "{:?}", seen.lock().unwrap());
    // Resources of another device, and the wrong format: Veach's errors, returned.
    let other = GpuContext::new().unwrap();
    let p = ra.progressive(&cfg).unwrap();
    let texture = |ctx: &GpuContext, format| {
        ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: None,
            size: wgpu::Extent3d {
                width: 8,
                height: 8,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::STORAGE_BINDING,
            view_formats: &[],
        })
    };
    let foreign = texture(&other, wgpu::TextureFormat::Rgba32Float);
    match p.resolve_to_texture(&foreign) {
        Err(Error::IncompatibleResource { resource, .. }) => {
            assert_eq!(resource, "the output texture")
        }
        other => panic!("a texture of another device gave {other:?}"),
    }
    let foreign = other.device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: 8 * 8 * 16,
        usage: wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    match p.resolve_to_buffer(&foreign) {
        Err(Error::IncompatibleResource { resource, .. }) => {
            assert_eq!(resource, "the output buffer")
        }
        other => panic!("a buffer of another device gave {other:?}"),
    }
    // Another device of the same instance: wgpu's own validation error, from the scopes.
    let (d2, q2) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("application's second device"),
        required_limits: veach::required_limits(&adapter),
        ..Default::default()
    }))
    .unwrap();
    let second = GpuContext::from_device(d2, q2, adapter.get_info()).unwrap();
    match p.resolve_to_texture(&texture(&second, wgpu::TextureFormat::Rgba32Float)) {
        Err(Error::IncompatibleResource { resource, .. }) => {
            assert_eq!(resource, "the output texture")
        }
        other => panic!("a texture of a second device gave {other:?}"),
    }
    let rgba8 = texture(&a, wgpu::TextureFormat::Rgba8Unorm);
    assert!(matches!(
        p.resolve_to_texture(&rgba8),
        Err(Error::IncompatibleResource { .. })
    ));
    p.resolve_to_texture(&texture(&a, wgpu::TextureFormat::Rgba32Float))
        .unwrap();
    a.wait().unwrap();
    assert_eq!(seen.lock().unwrap().len(), 1, "{:?}", seen.lock().unwrap());
}

/// The test adapter.
fn gpu_adapter() -> wgpu::Adapter {
    application_device(wgpu::Limits::default()).0
}

/// A progressive render is owned (it outlives the `Renderer` value it came from and moves to
/// another thread) and steerable: `set_camera` restarts the accumulation with no new GPU
/// memory and no new pipeline, and its image is, bit for bit, a fresh renderer's from that
/// camera (pt); `set_method` and `resize` render the new configuration.
#[test]
fn a_progressive_render_is_owned_and_steered_without_uploading_again() {
    let mut scene = veach_tests::cornell();
    let ctx = GpuContext::new().unwrap();
    let cfg = RenderConfig {
        width: 24,
        height: 16,
        max_depth: 4,
        ..Default::default()
    };
    let mut p = {
        let r = Renderer::new(&ctx, &scene).unwrap();
        r.progressive(&cfg).unwrap()
    };
    let mut p = std::thread::spawn(move || {
        assert!(p.run_pass().unwrap());
        p
    })
    .join()
    .unwrap();
    let (memory, pipelines) = (ctx.memory_in_use(), p.read().unwrap().stats.pipelines);
    let moved = Camera::look_at(
        scene.camera.position() + Vec3::new(0.1, 0.05, -0.2),
        Vec3::new(0.0, 0.8, 0.0),
        Vec3::Y,
        0.7,
    );
    p.set_camera(moved).unwrap();
    assert_eq!(p.passes(), 0);
    for _ in 0..3 {
        assert!(p.run_pass().unwrap());
    }
    let steered = p.read().unwrap();
    assert_eq!(
        ctx.memory_in_use(),
        memory,
        "set_camera allocated GPU memory"
    );
    assert_eq!(
        steered.stats.pipelines, pipelines,
        "set_camera compiled pipelines"
    );
    scene.camera = moved;
    let fresh = Renderer::new(&ctx, &scene)
        .unwrap()
        .render(&RenderConfig {
            spp: 3,
            ..cfg.clone()
        })
        .unwrap();
    assert_eq!(
        steered.film.mean, fresh.film.mean,
        "the steered render differs from a fresh one"
    );
    assert_eq!(steered.film.samples, 3);
    p.set_method(Method::Bpt).unwrap();
    assert!(p.run_pass().unwrap());
    let bpt = p.read().unwrap();
    assert!(bpt.stats.pipelines > pipelines && bpt.film.mean.mean() > 0.0);
    p.resize(8, 4).unwrap();
    assert!(p.run_pass().unwrap());
    let small = p.read().unwrap().film.mean;
    assert_eq!(
        (small.width, small.height, p.config().method),
        (8, 4, Method::Bpt)
    );
}

/// Cancellation within a pass: a bidirectional pass of 256 × 256 (one batch of paths, 2 × 10
/// bounces) is stopped a quarter of the way in by its cancel token from another thread, and
/// `run_pass` returns `false` within half a pass's time of the cancel (the bound is two
/// bounces' work, a tenth of this pass; measured alone, 6 ms of a 0.49 s pass; half leaves
/// room for the other tests sharing the cores), with the accumulation restarted; the next
/// pass renders normally.
#[test]
fn a_pass_is_cancelled_within_a_bounce_or_two() {
    let r = Renderer::new(gpu(), &veach_tests::cornell()).unwrap();
    let mut p = r
        .progressive(&RenderConfig {
            method: Method::Bpt,
            width: 256,
            height: 256,
            ..Default::default()
        })
        .unwrap();
    let token = p.cancel_token();
    let t = Instant::now();
    assert!(p.run_pass().unwrap());
    let pass = t.elapsed();
    let cancelled_at = Arc::new(std::sync::Mutex::new(None));
    let setter = {
        let (token, at) = (token.clone(), cancelled_at.clone());
        std::thread::spawn(move || {
            std::thread::sleep(pass / 4);
            *at.lock().unwrap() = Some(Instant::now());
            token.cancel();
        })
    };
    let done = p.run_pass().unwrap();
    let returned = Instant::now();
    setter.join().unwrap();
    let latency = returned - cancelled_at.lock().unwrap().expect("the cancel ran");
    assert!(
        !done,
        "the pass finished before the cancel ({pass:?} a pass)"
    );
    assert_eq!(p.passes(), 0);
    assert!(!token.is_cancelled());
    // A full pass again, in the same conditions as the cancelled one (the machine's speed
    // drifts, and other tests share its cores): the slower of the two is the yardstick.
    let t = Instant::now();
    assert!(p.run_pass().unwrap());
    let pass = pass.max(t.elapsed());
    assert_eq!(p.passes(), 1);
    eprintln!(
        "cancel latency {latency:?}, a pass {pass:?}: {:.0}%",
        100.0 * latency.as_secs_f64() / pass.as_secs_f64()
    );
    assert!(
        latency < pass / 2,
        "cancelling took {latency:?}; a pass takes {pass:?}"
    );
}

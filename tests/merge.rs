//! Vertex merging (vcm, ppm): the GPU-built grid finds exactly the light vertices within the
//! radius, and both methods converge to the bidirectional path tracer's image.

use bytemuck::Zeroable;
use veach::gpu::SceneBuffers;
use veach::gpu::layout::{GpuFrame, GpuLightVertex};
use veach::{Material, Method, RenderConfig, Renderer, Scene};
use veach_tests::*;
use wgpu::util::DeviceExt;

/// Bindings of the grid harness's group 1: the frame, the test kernel's queries and results,
/// and the path-state buffers the grid kernels read and write.
const FRAME: u32 = 0;
const LIGHT_VERTICES: u32 = 11;
const PATH_MIS: u32 = 12;
const GRID: u32 = 19;
const POINTS: u32 = 20;
const TEST_IO: u32 = 21;
/// test_grid.wgsl's TEST_GRID_MAX.
const TEST_GRID_MAX: usize = 62;

/// Builds the grid with the library's three kernels over `slots` light subpath slots of
/// `vertices` (position per slot and vertex, `counts[slot]` of them stored), then queries
/// `queries` with test_grid.wgsl; returns per query (count found, entries visited, the first
/// indices found).
fn grid_queries(
    vertices: &[[f32; 3]],
    counts: &[u32],
    max_depth: u32,
    radius: f32,
    cells: u32,
    queries: &[[f32; 3]],
) -> Vec<(u32, u32, Vec<u32>)> {
    let ctx = gpu();
    let dev = &ctx.device;
    let mut scene = Scene::new();
    let m = scene.add_material(Material::diffuse(glam::Vec3::ONE));
    scene
        .add_mesh(
            &[glam::Vec3::ZERO, glam::Vec3::X, glam::Vec3::Y],
            &[],
            &[[0, 1, 2]],
            m,
        )
        .unwrap();
    let buffers = SceneBuffers::new(ctx, &scene).unwrap();
    let slots = counts.len() as u32;
    let frame = GpuFrame {
        path_count: slots,
        max_depth,
        pass_index: queries.len() as u32,
        merge_radius: radius,
        grid_cells: cells,
        ..GpuFrame::zeroed()
    };
    let mut lv = vec![GpuLightVertex::zeroed(); vertices.len()];
    for (v, p) in lv.iter_mut().zip(vertices) {
        v.position = [p[0], p[1], p[2], 0.0];
    }
    let mis: Vec<[u32; 4]> = counts.iter().map(|&c| [0, 0, c, 0]).collect();
    let mut io: Vec<u32> = queries
        .iter()
        .flat_map(|q| [q[0].to_bits(), q[1].to_bits(), q[2].to_bits(), 0])
        .collect();
    io.resize(queries.len() * (4 + TEST_GRID_MAX + 2), 0);
    let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
    let init = |contents: &[u8], usage| {
        dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents,
            usage,
        })
    };
    let frame_buf = init(bytemuck::bytes_of(&frame), wgpu::BufferUsages::UNIFORM);
    let lv_buf = init(bytemuck::cast_slice(&lv), storage);
    let mis_buf = init(bytemuck::cast_slice(&mis), storage);
    let grid_buf = init(&vec![0u8; cells as usize * 4], storage);
    let points_buf = init(&vec![0u8; vertices.len().max(1) * 16], storage);
    let io_buf = init(bytemuck::cast_slice(&io), storage);
    let entry = buffer_entry;
    let rw = wgpu::BufferBindingType::Storage { read_only: false };
    let layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: None,
        entries: &[
            entry(FRAME, wgpu::BufferBindingType::Uniform),
            entry(LIGHT_VERTICES, rw),
            entry(PATH_MIS, rw),
            entry(GRID, rw),
            entry(POINTS, rw),
            entry(TEST_IO, rw),
        ],
    });
    let group = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &layout,
        entries: &[
            (FRAME, &frame_buf),
            (LIGHT_VERTICES, &lv_buf),
            (PATH_MIS, &mis_buf),
            (GRID, &grid_buf),
            (POINTS, &points_buf),
            (TEST_IO, &io_buf),
        ]
        .map(|(binding, b)| wgpu::BindGroupEntry {
            binding,
            resource: b.as_entire_binding(),
        }),
    });
    let pl = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: None,
        bind_group_layouts: &[Some(&buffers.layout), Some(&layout)],
        immediate_size: 0,
    });
    let pipeline = |name: &str, src: String, constants: &[(&str, f64)]| {
        veach::shader::validate(name, &src).unwrap();
        let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(name),
            layout: Some(&pl),
            module: &module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                ..Default::default()
            },
            cache: None,
        })
    };
    let slot_groups = slots.div_ceil(64);
    let insert = || veach::shader::kernel_source("grid_insert").unwrap();
    let steps = [
        (
            pipeline("grid_count", insert(), &[("SCATTER", 0.0)]),
            slot_groups,
        ),
        (
            pipeline(
                "grid_scan",
                veach::shader::kernel_source("grid_scan").unwrap(),
                &[],
            ),
            1,
        ),
        (
            pipeline("grid_scatter", insert(), &[("SCATTER", 1.0)]),
            slot_groups,
        ),
        (
            pipeline("test_grid", test_kernel_source("test_grid"), &[]),
            (queries.len() as u32).div_ceil(64),
        ),
    ];
    let mut enc = dev.create_command_encoder(&Default::default());
    for (p, groups) in &steps {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(p);
        pass.set_bind_group(0, &buffers.bind_group, &[]);
        pass.set_bind_group(1, &group, &[]);
        // One workgroup row: the test's slot counts stay far below 65535 × 64.
        pass.dispatch_workgroups(*groups, 1, 1);
    }
    ctx.queue.submit([enc.finish()]);
    let out: Vec<u32> = ctx.read_buffer(&io_buf).unwrap();
    let base = queries.len() * 4;
    (0..queries.len())
        .map(|i| {
            let r = &out[base + i * (TEST_GRID_MAX + 2)..base + (i + 1) * (TEST_GRID_MAX + 2)];
            let n = (r[0] as usize).min(TEST_GRID_MAX);
            (r[0], r[1], r[2..2 + n].to_vec())
        })
        .collect()
}

/// The grid finds exactly the light vertices within the radius: 4096 light subpath slots of
/// 0-6 stored vertices (max depth 6) in [−1, 1]³, a third of them with coordinates on cell
/// borders (integer multiples of the cell size 2r(1 + 1e-4), as the kernels compute it) and
/// queries at random points, on vertices, on cell borders and at exactly r along an axis from a
/// vertex; with the grid's own bucket count (2^14: few buckets shared) and with 256 buckets
/// (every bucket shared by many cells, and two corners of a query often in one bucket). Each
/// query's set must equal the brute-force CPU search by the same f32 test |v − q|² ≤ r²,
/// except vertices within 1e-5 relative of the radius (the GPU may fuse the dot product's
/// multiply-adds), which are counted and must be few.
#[test]
fn the_grid_finds_exactly_the_light_vertices_within_the_radius() {
    let max_depth = 6u32;
    let slots = 4096usize;
    let radius = 0.05f32;
    let cell = 2.0 * radius * (1.0 + 1e-4);
    let mut rng = Pcg::new(17);
    let mut vertices = vec![[0.0f32; 3]; slots * max_depth as usize];
    let counts: Vec<u32> = (0..slots)
        .map(|_| rng.next_u32() % (max_depth + 1))
        .collect();
    let mut stored = Vec::new();
    for (s, &count) in counts.iter().enumerate() {
        for k in 0..count as usize {
            let mut p = [0.0f32; 3];
            for c in &mut p {
                *c = rng.f32() * 2.0 - 1.0;
                if rng.next_u32().is_multiple_of(3) {
                    // On a cell border.
                    *c = (*c / cell).round() * cell;
                }
            }
            let v = s * max_depth as usize + k;
            vertices[v] = p;
            stored.push(v as u32);
        }
    }
    let mut queries = Vec::new();
    for i in 0..6000 {
        let q = match i % 4 {
            0 => [0, 1, 2].map(|_| rng.f32() * 2.2 - 1.1),
            1 => vertices[stored[rng.next_u32() as usize % stored.len()] as usize],
            2 => [0, 1, 2].map(|_| ((rng.f32() * 2.0 - 1.0) / cell).round() * cell),
            _ => {
                let mut p = vertices[stored[rng.next_u32() as usize % stored.len()] as usize];
                let axis = rng.next_u32() as usize % 3;
                p[axis] += if rng.next_u32().is_multiple_of(2) {
                    radius
                } else {
                    -radius
                };
                p
            }
        };
        queries.push(q);
    }
    for cells in [1u32 << 14, 256] {
        let found = grid_queries(&vertices, &counts, max_depth, radius, cells, &queries);
        let (mut ambiguous, mut total, mut visited) = (0usize, 0usize, 0u64);
        for (qi, (q, (count, seen, got))) in queries.iter().zip(&found).enumerate() {
            let mut want = Vec::new();
            let mut maybe = Vec::new();
            for &v in &stored {
                let p = vertices[v as usize];
                let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if (d2 - radius * radius).abs() <= 1e-5 * radius * radius {
                    maybe.push(v);
                } else if d2 <= radius * radius {
                    want.push(v);
                }
            }
            assert!(
                (*count as usize) <= TEST_GRID_MAX,
                "query {qi}: {count} found, more than the test records"
            );
            let mut got = got.clone();
            got.sort_unstable();
            let n = got.len();
            got.dedup();
            assert_eq!(got.len(), n, "query {qi} at {q:?}: a vertex found twice");
            let exact: Vec<u32> = got.iter().copied().filter(|v| !maybe.contains(v)).collect();
            want.sort_unstable();
            assert_eq!(
                exact, want,
                "query {qi} at {q:?} ({cells} buckets): the grid's set differs from the brute-force search"
            );
            ambiguous += maybe.len();
            total += want.len();
            visited += u64::from(*seen);
        }
        eprintln!(
            "{cells} buckets: {} queries, {total} vertices within r found, {ambiguous} within 1e-5 of r, {:.1} entries visited per query",
            queries.len(),
            visited as f64 / queries.len() as f64
        );
        assert!(total > 5000, "too few vertices within the radius: {total}");
        // About one per query at r along an axis (a quarter of them).
        assert!(
            ambiguous < queries.len() / 3,
            "{ambiguous} borderline vertices"
        );
    }
}

fn scene_file(name: &str) -> Scene {
    Scene::from_gltf(format!(
        "{}/../assets/scenes/{name}.gltf",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

/// Per block of `blocks` (pixel indices), the mean over `batches` independent renders (seeds
/// `first_seed` + k) of the block's mean, and the variance of that mean from the batches: the
/// pixels of one render are correlated for the methods that merge (neighbouring pixels merge
/// with the same light vertices), so a block's variance is estimated from its own batch
/// means, not from its pixels'.
fn block_batches(
    r: &Renderer,
    cfg: &RenderConfig,
    batches: u32,
    first_seed: u32,
    blocks: &[Vec<usize>],
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut sum = vec![[0.0f64; 3]; blocks.len()];
    let mut sq = vec![[0.0f64; 3]; blocks.len()];
    for k in 0..batches {
        let out = r
            .render(&RenderConfig {
                seed: first_seed + k,
                ..cfg.clone()
            })
            .unwrap();
        assert_eq!(out.film.mean.non_finite_pixels(), 0);
        assert_eq!(out.stats.nan_samples_discarded, 0);
        for (b, pixels) in blocks.iter().enumerate() {
            for c in 0..3 {
                let v = pixels
                    .iter()
                    .map(|&i| f64::from(out.film.mean.pixels[i][c]))
                    .sum::<f64>()
                    / pixels.len() as f64;
                sum[b][c] += v;
                sq[b][c] += v * v;
            }
        }
    }
    mean_and_variance(&sum, &sq, batches)
}

/// vcm and ppm against bpt on `scene` at `w` × `h`, max depth `depth`, first-pass radii
/// `radii` (vcm, ppm) and passes per batch `spp` (vcm, ppm): each method 64 independent
/// batches (radius r0 · i^(−1/8) over a batch's passes), bpt 32 batches of 32 passes; the
/// z-test of [`z_test`] (≥ 99% within 3.89σ, none beyond 5σ, image means within 4σ) on
/// blocks of pixels (vcm 2×2, ppm `ppm_block` square), each block's variance from its own
/// batch means ([`block_batches`]), over the blocks whose pixels' 3×3 neighbourhoods see one
/// plane (two pixels around every edge pixel): at an edge connections have infinite variance,
/// and a merge disc there straddles two surfaces (a bias of the order of the radius). A pass's
/// merge set is the image's w · h light subpaths, so a merge disc holds about one light
/// vertex: ppm's per-pixel batch means are skewed (most passes find no light vertex in a
/// pixel's discs, a few find one, and on a glossy receiver one whose direction falls in the
/// lobe is rare and large), and a block's mean gathers as many merges as its pixels together.
fn merging_converges_to_bpt(
    name: &str,
    scene: &Scene,
    (w, h, depth): (u32, u32, u32),
    radii: (f32, f32),
    spp: (u32, u32),
    ppm_block: u32,
) {
    let r = Renderer::new(gpu(), scene).unwrap();
    // Independent samples, as in tests/bidirectional.rs and for the same reason: the
    // tolerances of z_test were set for them.
    let base = RenderConfig {
        width: w,
        height: h,
        max_depth: depth,
        sampler: veach::Sampler::Independent,
        ..Default::default()
    };
    let edges = pixels_seeing_more_than_one_plane(scene, w, h);
    let dilate = |m: &[bool]| -> Vec<bool> {
        (0..m.len())
            .map(|i| any_neighbour(w, h, i, |j| m[j]))
            .collect()
    };
    let near_edge = dilate(&dilate(&edges));
    // The s × s blocks away from edges: block (bx, by) holds pixels (s·bx + dx, s·by + dy).
    let blocks_of = |s: u32| -> Vec<Vec<usize>> {
        (0..(w / s) * (h / s))
            .map(|b| {
                let (x, y) = (s * (b % (w / s)), s * (b / (w / s)));
                (0..s * s)
                    .map(|d| ((y + d / s) * w + x + d % s) as usize)
                    .collect::<Vec<_>>()
            })
            .filter(|p| p.iter().all(|&i| !near_edge[i]))
            .collect()
    };
    let bpt = RenderConfig {
        method: Method::Bpt,
        spp: 32,
        ..base.clone()
    };
    for (method, radius, spp, s) in [
        (Method::Vcm, radii.0, spp.0, 2),
        (Method::Ppm, radii.1, spp.1, ppm_block),
    ] {
        let blocks = blocks_of(s);
        let least = 600 / (s * s) as usize;
        assert!(
            blocks.len() >= least,
            "{name}: only {} blocks of {s}×{s} away from edges",
            blocks.len()
        );
        let (bm, bv) = block_batches(&r, &bpt, 32, 90_000, &blocks);
        let cfg = RenderConfig {
            method,
            spp,
            merge: veach::MergeOptions {
                radius: Some(radius),
                ..Default::default()
            },
            ..base.clone()
        };
        let (m, v) = block_batches(&r, &cfg, 64, 1000, &blocks);
        z_test(
            &format!("{name}: {method} (r0 {radius}) vs bpt, {s}×{s} blocks"),
            &m,
            &v,
            &bm,
            &bv,
            &vec![false; blocks.len()],
        );
    }
}

/// vcm and ppm converge to bpt's image on the Cornell box (48×48, max depth 5, 8 and 16
/// passes a batch; r0 0.02 and 0.04 of the box's half-width 1).
#[test]
fn vcm_and_ppm_converge_to_bpt_on_the_cornell_box() {
    merging_converges_to_bpt(
        "cornell-box",
        &cornell(),
        (48, 48, 5),
        (0.02, 0.04),
        (8, 16),
        2,
    );
}

/// vcm and ppm converge to bpt's image on the glossy corner (a glossy floor, roughness 0.15,
/// where merging's and the connections' weights both matter; 48×48, max depth 5, 8 and 32
/// passes a batch, r0 0.02 for both). ppm is compared on 8×8 blocks (22 away from the edges):
/// its merges on the glossy floor are so skewed that even one ppm render of 4096 passes has
/// 2×2 blocks from 0.63 to 2.2 of bpt's, most below (its image mean 0.1% off), and at 32
/// passes a batch 23 of 450 2×2 blocks and 3 of 108 4×4 blocks fall beyond 3.89σ, all low; a
/// larger radius (0.05) does worse (7 of 108), by the blur of the glossy highlight it adds.
#[test]
fn vcm_and_ppm_converge_to_bpt_on_the_glossy_corner() {
    merging_converges_to_bpt(
        "glossy-corner",
        &scene_file("glossy-corner"),
        (48, 48, 5),
        (0.02, 0.02),
        (8, 32),
        8,
    );
}

/// A merge radius so large that one gather visits more light vertices than lavapipe's loop
/// budget (65535 iterations of an invocation's loops together) fails with `Error::LoopLimit`
/// there, instead of returning an image darkened by the vertices it never visited: ppm in the
/// white furnace (an emissive sphere of albedo 0.95 seen from inside, where light subpaths
/// store a vertex at nearly every bounce: about 9 of max depth 10, so some 80 000 for 96×96
/// light subpaths), every camera vertex merging with all of them (radius 100, the sphere's
/// is 1). On an adapter without the limit it renders, and nothing is cut short.
#[test]
fn a_merge_radius_beyond_the_loop_budget_fails_with_loop_limit() {
    let scene = furnace(glam::Vec3::splat(0.95), glam::Vec3::splat(0.5));
    let r = Renderer::new(gpu(), &scene).unwrap();
    let cfg = RenderConfig {
        method: Method::Ppm,
        width: 96,
        height: 96,
        spp: 1,
        max_depth: 10,
        merge: veach::MergeOptions {
            radius: Some(100.0),
            ..Default::default()
        },
        ..Default::default()
    };
    match r.render(&cfg) {
        Err(veach::Error::LoopLimit { loops }) => {
            assert!(
                is_lavapipe(),
                "{loops} loops cut short on {:?}",
                gpu().adapter_info
            );
            assert!(loops >= 96 * 96 / 2, "only {loops} gathers cut short");
        }
        Err(e) => panic!("{e}"),
        Ok(out) => {
            assert!(
                !is_lavapipe(),
                "lavapipe ran gathers of 80k vertices to the end"
            );
            assert_eq!(out.stats.traversals_cut_short, 0);
        }
    }
}

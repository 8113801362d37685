//! Every kernel assembles, parses and validates with naga, and every Rust GPU struct matches
//! its WGSL declaration byte for byte. Needs no GPU.

use veach::gpu::layout::all_layouts;
use veach::shader::{BENCH_KERNELS, KERNELS, kernel_source, validate};
use veach_tests::{TEST_KERNELS, test_kernel_source};

#[test]
fn every_kernel_assembles_and_validates_with_naga() {
    for (name, _) in KERNELS.iter().chain(BENCH_KERNELS) {
        let src = kernel_source(name).unwrap_or_else(|e| panic!("{e}"));
        if let Err(e) = validate(name, &src) {
            panic!("{e}");
        }
    }
    for (name, _) in TEST_KERNELS {
        if let Err(e) = validate(name, &test_kernel_source(name)) {
            panic!("{e}");
        }
    }
}

/// The splat kernels also validate in their variant without f32 atomics (compare-exchange).
#[test]
fn every_kernel_validates_with_the_compare_exchange_splat_variant() {
    for (name, _) in KERNELS {
        let src = veach::shader::kernel_source_with(name, &[("splat", "splat_cas")]).unwrap();
        if let Err(e) = validate(name, &src) {
            panic!("{e}");
        }
    }
}

#[test]
fn unknown_import_is_an_error_naming_the_module() {
    let err = kernel_source("no_such_kernel").unwrap_err();
    assert!(err.to_string().contains("no such kernel"), "{err}");
}

/// Finds the struct `name` in any kernel's module and compares size and member offsets with
/// the Rust layout.
#[test]
fn rust_gpu_structs_match_naga_reflection_of_wgsl() {
    let modules: Vec<naga::Module> = KERNELS
        .iter()
        .map(|(n, _)| validate(n, &kernel_source(n).unwrap()).unwrap())
        .collect();
    for layout in all_layouts() {
        let found = modules.iter().find_map(|m| {
            m.types.iter().find_map(|(_, ty)| match &ty.inner {
                naga::TypeInner::Struct { members, span }
                    if ty.name.as_deref() == Some(layout.wgsl_name) =>
                {
                    Some((members.clone(), *span))
                }
                _ => None,
            })
        });
        let (members, span) = found
            .unwrap_or_else(|| panic!("WGSL struct {} not found in any kernel", layout.wgsl_name));
        assert_eq!(
            span as usize, layout.size,
            "{}: WGSL size {span} vs Rust {}",
            layout.wgsl_name, layout.size
        );
        assert_eq!(
            members.len(),
            layout.fields.len(),
            "{}: member count",
            layout.wgsl_name
        );
        for (m, (fname, off)) in members.iter().zip(&layout.fields) {
            assert_eq!(
                m.name.as_deref(),
                Some(*fname),
                "{}: member order",
                layout.wgsl_name
            );
            assert_eq!(
                m.offset as usize, *off,
                "{}.{fname}: WGSL offset {} vs Rust {off}",
                layout.wgsl_name, m.offset
            );
        }
    }
}

/// Specialisation removes code, not just skips it: the shading kernels assembled for a scene
/// without transmissive materials and without punctual lights (what `SceneFeatures::absent`
/// names for the Cornell box) contain no call of the glass interface's Fresnel term, no
/// refraction and no punctual light sampling, while the full kernels do; both validate.
#[test]
fn kernels_for_a_scene_without_glass_or_punctual_lights_contain_none_of_their_code() {
    let aliases = [("splat", "splat_f32")];
    let glass = [
        "return fresnel_dielectric(",
        "prob, BSDF_DELTA | BSDF_TRANSMISSION)",
    ];
    let punctual = [
        "spot_falloff(l, ",
        "= sample_uniform_cone(",
        "= sample_uniform_sphere(u_dir)",
    ];
    for kernel in [
        "camera_shade",
        "light_shade",
        "light_generate",
        "vpl_gather",
    ] {
        let full = veach::shader::kernel_source_variant(kernel, &aliases, &[]).unwrap();
        let lean = veach::shader::kernel_source_variant(
            kernel,
            &aliases,
            &["HAS_TRANSMISSION", "HAS_PUNCTUAL"],
        )
        .unwrap();
        validate(kernel, &full).unwrap();
        validate(kernel, &lean).unwrap();
        let uses_bsdf = full.contains("fn bsdf_sample(");
        let uses_lights = full.contains("fn sample_light(");
        for needle in glass.iter().filter(|_| uses_bsdf) {
            assert!(
                full.contains(needle),
                "{kernel}: full kernel lacks {needle}"
            );
            assert!(!lean.contains(needle), "{kernel}: lean kernel has {needle}");
        }
        for needle in punctual.iter().filter(|_| uses_lights) {
            assert!(
                full.contains(needle),
                "{kernel}: full kernel lacks {needle}"
            );
            assert!(!lean.contains(needle), "{kernel}: lean kernel has {needle}");
        }
        assert!(lean.len() < full.len(), "{kernel}: nothing left out");
    }
    let cornell = veach::Scene::from_gltf(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenes/cornell-box.gltf"
    ))
    .unwrap();
    assert_eq!(
        veach::gpu::SceneFeatures::of(&cornell).absent(),
        ["HAS_TRANSMISSION", "HAS_PUNCTUAL"]
    );
}

/// The assembler's `#if` blocks are balanced and nest, and an unbalanced one is an error.
#[test]
fn feature_blocks_nest_and_unbalanced_ones_are_errors() {
    let src = "a\n#if X\nb\n#if Y\nc\n#else\nd\n#endif\n#else\ne\n#endif\nf\n";
    let lines = |without: &[&str]| {
        veach::shader::assemble_variant("t", src, &[], without)
            .unwrap()
            .lines()
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    assert_eq!(lines(&[]), ["a", "b", "c", "f"]);
    assert_eq!(lines(&["Y"]), ["a", "b", "d", "f"]);
    assert_eq!(lines(&["X"]), ["a", "e", "f"]);
    for bad in ["#if X\na\n", "a\n#endif\n", "#else\n"] {
        assert!(
            veach::shader::assemble_variant("t", bad, &[], &[]).is_err(),
            "{bad:?}"
        );
    }
}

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
/// of Lambertian materials without transmission, punctual lights, environment, textures and
/// alpha (what `SceneFeatures::absent` names for the Cornell box) contain no GGX sampling or
/// evaluation, no mirror, no call of the glass interface's Fresnel term, no refraction, no
/// punctual light sampling, no environment map lookup or sampling, no texture evaluation and
/// no alpha test in traversal, while the full kernels do; both validate.
#[test]
fn kernels_for_a_scene_without_glass_punctual_lights_environment_or_textures_contain_none_of_their_code()
 {
    let aliases = [("splat", "splat_f32")];
    let glass = [
        "return fresnel_dielectric(",
        "prob, BSDF_DELTA | BSDF_TRANSMISSION, scale)",
    ];
    let specular = [
        "= ggx_sample_vndf(wo_l, p.alpha, u.xy)",
        "= ggx_vndf_reflect_pdf(d, cos_o, p.alpha)",
        "w * fr / prob, prob, BSDF_DELTA, 1.0)",
    ];
    let punctual = [
        "spot_falloff(l, ",
        "= sample_uniform_cone(",
        "= sample_uniform_sphere(u_dir)",
    ];
    let environment = ["= env_sample(l, ", "env_luminance(le) * l.position.w"];
    let textures = ["= textured_material(m, sp.tri, "];
    let alpha = ["hit = alpha_opaque(prim, "];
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
            &[
                "HAS_SPECULAR",
                "HAS_TRANSMISSION",
                "HAS_PUNCTUAL",
                "HAS_ENVIRONMENT",
                "HAS_TEXTURES",
                "HAS_ALPHA",
            ],
        )
        .unwrap();
        validate(kernel, &full).unwrap();
        validate(kernel, &lean).unwrap();
        let uses_bsdf = full.contains("fn bsdf_sample(");
        let uses_lights = full.contains("fn sample_light(");
        for needle in glass.iter().chain(&specular).filter(|_| uses_bsdf) {
            assert!(
                full.contains(needle),
                "{kernel}: full kernel lacks {needle}"
            );
            assert!(!lean.contains(needle), "{kernel}: lean kernel has {needle}");
        }
        for needle in punctual.iter().chain(&environment).filter(|_| uses_lights) {
            assert!(
                full.contains(needle),
                "{kernel}: full kernel lacks {needle}"
            );
            assert!(!lean.contains(needle), "{kernel}: lean kernel has {needle}");
        }
        let shades = full.contains("fn shading_point(");
        let traces = full.contains("fn traversal_step(");
        for needle in textures
            .iter()
            .filter(|_| shades)
            .chain(alpha.iter().filter(|_| traces))
        {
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
        [
            "HAS_SPECULAR",
            "HAS_TRANSMISSION",
            "HAS_PUNCTUAL",
            "HAS_ENVIRONMENT",
            "HAS_TEXTURES",
            "HAS_ALPHA"
        ]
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

/// The names of a kernel header's `Reads:`, `Writes:` or `Reads/writes:` list: the first word
/// of each comma-separated item (notes in parentheses and brackets, and `[].field`, ignored),
/// up to the next list or the end of the comment block.
fn header_lists(src: &str) -> [Vec<String>; 3] {
    let header: String = src
        .lines()
        .take_while(|l| l.starts_with("//"))
        .map(|l| l.trim_start_matches("//").trim())
        .collect::<Vec<_>>()
        .join(" ");
    // Drop parenthesised and bracketed notes.
    let mut text = String::new();
    let mut depth = 0;
    for ch in header.chars() {
        match ch {
            '(' | '[' => depth += 1,
            ')' | ']' => depth -= 1,
            _ if depth == 0 => text.push(ch),
            _ => {}
        }
    }
    let mut lists: [Vec<String>; 3] = Default::default();
    for (k, label) in ["Reads:", "Writes:", "Reads/writes:"].iter().enumerate() {
        let mut rest = text.as_str();
        while let Some(at) = rest.find(label) {
            // "Reads:" must not match inside "Reads/writes:".
            let after = &rest[at + label.len()..];
            rest = after;
            let end = ["Reads:", "Writes:", "Reads/writes:", ". "]
                .iter()
                .filter_map(|l| after.find(l))
                .min()
                .unwrap_or(after.len());
            for item in after[..end].split(',') {
                let word: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                if !word.is_empty() {
                    lists[k].push(word);
                }
            }
        }
    }
    lists
}

/// Each kernel's header names exactly the bindings its entry point reads and writes (naga's
/// analysis of the assembled WGSL, called functions included): `Reads:` the ones only read,
/// `Writes:` (or `Reads/writes:`) the ones written; `scene` stands for bind group 0's
/// textures and uniform. A header that drifts from the code fails here.
#[test]
fn kernel_headers_name_the_bindings_they_read_and_write() {
    let scene = ["bvh_texels", "shading_info", "shading_texels"];
    let mut problems = Vec::new();
    for (name, body) in KERNELS.iter().chain(BENCH_KERNELS) {
        let src = kernel_source(name).unwrap();
        let module = naga::front::wgsl::parse_str(&src).unwrap();
        let info = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap();
        let ep = info.get_entry_point(0);
        let (mut reads, mut writes) = (Vec::new(), Vec::new());
        for (h, var) in module.global_variables.iter() {
            let used = ep[h];
            // Bindings only, not the module's private variables.
            let (Some(var_name), Some(_)) = (var.name.clone(), var.binding.as_ref()) else {
                continue;
            };
            let var_name = if scene.contains(&var_name.as_str()) {
                "scene".to_string()
            } else {
                var_name
            };
            let written = used.contains(naga::valid::GlobalUse::WRITE);
            if written && !writes.contains(&var_name) {
                writes.push(var_name);
            } else if !written
                && used.contains(naga::valid::GlobalUse::READ)
                && !reads.contains(&var_name)
            {
                reads.push(var_name);
            }
        }
        let [r, w, rw] = header_lists(body);
        let listed_write = |v: &String| w.contains(v) || rw.contains(v);
        for v in &writes {
            if !listed_write(v) {
                problems.push(format!("{name}: writes {v}, not in its header's Writes"));
            }
        }
        for v in &reads {
            if !r.contains(v) && !rw.contains(v) {
                problems.push(format!("{name}: reads {v}, not in its header's Reads"));
            }
        }
        for v in r.iter() {
            if !reads.contains(v) && !writes.contains(v) {
                problems.push(format!(
                    "{name}: its header's Reads names {v}, which it does not use"
                ));
            }
        }
        for v in w.iter().chain(&rw) {
            if !writes.contains(v) {
                problems.push(format!(
                    "{name}: its header's Writes names {v}, which it does not write"
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// Each kernel binds only the path-state bindings its entry point uses (the scheduler builds
/// its layout from naga's analysis), so the storage buffers a device must offer per stage are
/// the most any one kernel uses, in every variant a scene can select: `minimum_limits` asks
/// for exactly that many (one more would be slack; one fewer fails a kernel).
#[test]
fn minimum_limits_are_the_most_storage_buffers_a_kernel_binds() {
    let mut most = (0u32, String::new());
    for (name, _) in KERNELS {
        for splat in ["splat_f32", "splat_cas"] {
            let src = veach::shader::kernel_source_with(name, &[("splat", splat)]).unwrap();
            let used = veach::shader::used_bindings(name, &src).unwrap();
            // Group 1's binding 0 is the frame uniform; group 0 holds textures and a uniform.
            let storage = used
                .iter()
                .filter(|&&(g, b)| (g == 1 && b != 0) || g == 2)
                .count() as u32;
            if storage > most.0 {
                most = (storage, format!("{name} ({splat})"));
            }
        }
    }
    assert_eq!(
        veach::minimum_limits().max_storage_buffers_per_shader_stage,
        most.0,
        "the most storage buffers per stage, of {}",
        most.1
    );
}

//! Every kernel assembles, parses and validates with naga, and every Rust GPU struct matches
//! its WGSL declaration byte for byte. Needs no GPU.

use veach::gpu::layout::all_layouts;
use veach::shader::{KERNELS, kernel_source, validate};

#[test]
fn every_kernel_assembles_and_validates_with_naga() {
    for (name, _) in KERNELS {
        let src = kernel_source(name).unwrap_or_else(|e| panic!("{e}"));
        if let Err(e) = validate(name, &src) {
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

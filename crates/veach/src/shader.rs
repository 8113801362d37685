//! WGSL assembly: kernels in `shaders/kernels/` pull shared modules from `shaders/shared/`
//! with `#import NAME` lines. Each module is included once, before the first file that imports
//! it. Everything is embedded in the binary at compile time.

use crate::error::{Error, Result};

macro_rules! embed {
    ($dir:literal, [$($name:literal),* $(,)?]) => {
        &[$(($name, include_str!(concat!("../../../shaders/", $dir, "/", $name, ".wgsl")))),*]
    };
}

/// Shared modules, by import name.
pub const MODULES: &[(&str, &str)] = embed!(
    "shared",
    [
        "scene",
        "math",
        "intersect",
        "cut_short",
        "converge",
        "converge_subgroup",
        "cast",
        "cast_rays",
        "rng",
        "material",
        "sampling",
        "bsdf",
        "frame",
        "path",
        "lights",
        "queue",
        "bpt",
        "connect",
        "resolve",
        "splat_f32",
        "splat_cas"
    ]
);

/// Kernels (one compute entry point `main` each), by name.
pub const KERNELS: &[(&str, &str)] = embed!(
    "kernels",
    [
        "cast_closest",
        "cast_any",
        "bench_reference_closest",
        "test_spawn",
        "test_bsdf",
        "camera_generate",
        "queue_setup_extend",
        "extend",
        "queue_setup_shadow",
        "shadow",
        "accumulate",
        "test_lights",
        "light_generate",
        "light_shade",
        "bpt_shade",
        "splat_shadow",
        "test_mis",
        "vpl_gather",
        "vpl_next_chunk",
        "resolve_buffer",
        "resolve_texture_rgba32float",
        "resolve_texture_rgba16float"
    ]
);

/// Assembles kernel `name` with its imports resolved.
pub fn kernel_source(name: &str) -> Result<String> {
    kernel_source_with(name, &[("splat", "splat_f32")])
}

/// Assembles kernel `name`, resolving `#import A` to module B for each alias `(A, B)`.
pub fn kernel_source_with(name: &str, aliases: &[(&str, &str)]) -> Result<String> {
    let src = KERNELS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, s)| *s)
        .ok_or_else(|| Error::Shader {
            name: name.into(),
            message: "no such kernel".into(),
        })?;
    let mut out = String::new();
    let mut included = Vec::new();
    expand(name, src, &mut out, &mut included, 0, aliases)?;
    Ok(out)
}

/// `source` with the declaration `const NAME: u32 = ...;` of each `(NAME, value)` of `sizes`
/// set to `value`: the sizes of function-scope arrays, which WGSL pipeline overrides cannot
/// set (the traversal stack's `STACK_SIZE`). A kernel that declares no such constant is
/// returned as it is, so a set of kernels can all be given the same sizes.
pub fn with_sizes(source: String, sizes: &[(&str, u32)]) -> String {
    sizes.iter().fold(source, |src, (name, value)| {
        let decl = format!("const {name}: u32 = ");
        match src.find(&decl) {
            Some(at) => {
                let end = at + src[at..].find(';').unwrap_or(src.len() - at);
                format!("{}{decl}{value}u{}", &src[..at], &src[end..])
            }
            None => src,
        }
    })
}

fn expand(
    name: &str,
    src: &str,
    out: &mut String,
    included: &mut Vec<String>,
    depth: usize,
    aliases: &[(&str, &str)],
) -> Result<()> {
    if depth > 16 {
        return Err(Error::Shader {
            name: name.into(),
            message: "#import nesting deeper than 16 (a cycle?)".into(),
        });
    }
    for line in src.lines() {
        if let Some(rest) = line.trim_start().strip_prefix("#import") {
            let module = rest.trim();
            let module = aliases
                .iter()
                .find(|(a, _)| *a == module)
                .map(|(_, b)| *b)
                .unwrap_or(module);
            if included.iter().any(|m| m == module) {
                continue;
            }
            let body = MODULES
                .iter()
                .find(|(n, _)| *n == module)
                .map(|(_, s)| *s)
                .ok_or_else(|| Error::Shader {
                    name: name.into(),
                    message: format!("#import {module}: no such module in shaders/shared"),
                })?;
            included.push(module.to_string());
            out.push_str(&format!("// ---- module {module} ----\n"));
            expand(module, body, out, included, depth + 1, aliases)?;
            out.push_str(&format!("// ---- end {module} ----\n"));
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    Ok(())
}

/// Parses and validates WGSL with naga, returning the module (used by tests and before
/// pipeline creation so a broken shader fails with a readable message).
pub fn validate(name: &str, source: &str) -> Result<naga::Module> {
    let module = naga::front::wgsl::parse_str(source).map_err(|e| Error::Shader {
        name: name.into(),
        message: e.emit_to_string(source),
    })?;
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .map_err(|e| Error::Shader {
        name: name.into(),
        message: e.emit_to_string(source),
    })?;
    Ok(module)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A size replaces the value of its constant's declaration and nothing else; a kernel
    /// without the constant is unchanged.
    #[test]
    fn sizes_rewrite_their_constants() {
        let src = kernel_source("cast_closest").unwrap();
        // The name the pipelines are given (gpu::STACK_SIZE) is the shader's.
        let out = with_sizes(src.clone(), &[(crate::gpu::STACK_SIZE, 31)]);
        assert!(out.contains("const STACK_SIZE: u32 = 31u;"));
        assert_eq!(
            out.replace("= 31u;", "").len(),
            src.replace("= 199u;", "").len()
        );
        validate("cast_closest", &out).unwrap();
        let film = kernel_source("accumulate").unwrap();
        assert_eq!(
            with_sizes(film.clone(), &[(crate::gpu::STACK_SIZE, 31)]),
            film
        );
    }
}

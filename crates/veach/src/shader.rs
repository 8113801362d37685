//! WGSL assembly: kernels in `shaders/kernels/` pull shared modules from `shaders/shared/`
//! with `#import NAME` lines. Each module is included once, before the first file that imports
//! it. Everything is embedded in the binary at compile time. One module is generated rather
//! than written: `#import constants` gives the constants the host shares with the kernels
//! (counter indices, technique flags, chunk and workgroup sizes, indirect-argument offsets),
//! written from their Rust definitions ([`constants_module`]), so they have one source.
//!
//! Code for a scene feature sits between `#if FEATURE`, optionally `#else`, and `#endif` lines
//! (nestable, within one file): a kernel assembled *without* that feature
//! ([`kernel_source_variant`]) contains none of it, so a scene that lacks it (no glass, no
//! punctual lights) compiles none of its code, rather than skipping it at run time. Every
//! feature is on unless it is named as absent.

use crate::error::{Error, Result};

macro_rules! embed {
    ($dir:literal, [$($name:literal),* $(,)?]) => {
        &[$(($name, include_str!(concat!("../shaders/", $dir, "/", $name, ".wgsl")))),*]
    };
}

/// Shared modules, by import name.
pub const MODULES: &[(&str, &str)] = embed!(
    "shared",
    [
        "scene",
        "textures",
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
        "film",
        "lights",
        "queue",
        "bpt",
        "connect",
        "shade",
        "grid",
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
        "cast_spawn",
        "camera_generate",
        "queue_setup_extend",
        "extend",
        "queue_setup_shadow",
        "shadow",
        "accumulate",
        "light_generate",
        "light_shade",
        "camera_shade",
        "splat_shadow",
        "vpl_gather",
        "vpl_next_chunk",
        "fold_splats",
        "grid_insert",
        "grid_scan",
        "merge",
        "resolve_buffer",
        "resolve_texture_rgba32float",
        "resolve_texture_rgba16float"
    ]
);

/// The benchmark's textbook traversal kernel (`shaders/bench/`), built only with the
/// `bench-reference` feature (for `veach bench` and the tests that check it).
#[cfg(feature = "bench-reference")]
pub const BENCH_KERNELS: &[(&str, &str)] = embed!("bench", ["bench_reference_closest"]);

/// Assembles kernel `name` with its imports resolved.
pub fn kernel_source(name: &str) -> Result<String> {
    kernel_source_with(name, &[("splat", "splat_f32")])
}

/// Assembles kernel `name`, resolving `#import A` to module B for each alias `(A, B)`.
pub fn kernel_source_with(name: &str, aliases: &[(&str, &str)]) -> Result<String> {
    kernel_source_variant(name, aliases, &[])
}

/// [`kernel_source_with`] without the code of the features in `without` (their `#if` blocks
/// dropped, their `#else` blocks kept).
pub fn kernel_source_variant(
    name: &str,
    aliases: &[(&str, &str)],
    without: &[&str],
) -> Result<String> {
    #[cfg(feature = "bench-reference")]
    let all = KERNELS.iter().chain(BENCH_KERNELS);
    #[cfg(not(feature = "bench-reference"))]
    let all = KERNELS.iter();
    let src = all
        .into_iter()
        .find(|(n, _)| *n == name)
        .map(|(_, s)| *s)
        .ok_or_else(|| Error::Shader {
            name: name.into(),
            message: "no such kernel".into(),
        })?;
    assemble_variant(name, src, aliases, without)
}

/// Assembles a kernel of the caller's (`source`, named `name` in errors) against Veach's
/// shared modules, resolving `#import A` to module B for each alias `(A, B)`: how the tests
/// build their own kernels over the real WGSL.
pub fn assemble(name: &str, source: &str, aliases: &[(&str, &str)]) -> Result<String> {
    assemble_variant(name, source, aliases, &[])
}

/// [`assemble`] without the code of the features in `without`.
pub fn assemble_variant(
    name: &str,
    source: &str,
    aliases: &[(&str, &str)],
    without: &[&str],
) -> Result<String> {
    let mut out = String::new();
    let mut included = Vec::new();
    let ctx = Expand { aliases, without };
    ctx.expand(name, source, &mut out, &mut included, 0)?;
    Ok(out)
}

/// What an assembly resolves imports with and which features it leaves out.
struct Expand<'a> {
    aliases: &'a [(&'a str, &'a str)],
    without: &'a [&'a str],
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

/// The generated `constants` module: `const NAME: u32 = VALUEu;` for each constant the host
/// shares with the kernels.
pub fn constants_module() -> String {
    let mut out = String::from(
        "// ---- module constants (generated from the Rust definitions: shader.rs) ----\n",
    );
    for (name, value) in crate::integrators::wavefront::shared_constants() {
        out.push_str(&format!("const {name}: u32 = {value}u;\n"));
    }
    out.push_str("// ---- end constants ----\n");
    out
}

impl Expand<'_> {
    fn expand(
        &self,
        name: &str,
        src: &str,
        out: &mut String,
        included: &mut Vec<String>,
        depth: usize,
    ) -> Result<()> {
        if depth > 16 {
            return Err(Error::Shader {
                name: name.into(),
                message: "#import nesting deeper than 16 (a cycle?)".into(),
            });
        }
        let err = |message: String| Error::Shader {
            name: name.into(),
            message,
        };
        // One entry per open #if: (this block's lines are kept, the enclosing block's are).
        let mut conditions: Vec<(bool, bool)> = Vec::new();
        let active = |c: &[(bool, bool)]| c.last().is_none_or(|&(on, outer)| on && outer);
        for line in src.lines() {
            let t = line.trim_start();
            if let Some(feature) = t.strip_prefix("#if ") {
                let outer = active(&conditions);
                conditions.push((!self.without.contains(&feature.trim()), outer));
                continue;
            }
            if t.starts_with("#else") {
                let top = conditions
                    .last_mut()
                    .ok_or_else(|| err("#else without #if".into()))?;
                top.0 = !top.0;
                continue;
            }
            if t.starts_with("#endif") {
                conditions
                    .pop()
                    .ok_or_else(|| err("#endif without #if".into()))?;
                continue;
            }
            if !active(&conditions) {
                continue;
            }
            if let Some(rest) = t.strip_prefix("#import") {
                let module = rest.trim();
                let module = self
                    .aliases
                    .iter()
                    .find(|(a, _)| *a == module)
                    .map(|(_, b)| *b)
                    .unwrap_or(module);
                if included.iter().any(|m| m == module) {
                    continue;
                }
                if module == "constants" {
                    included.push(module.to_string());
                    out.push_str(&constants_module());
                    continue;
                }
                let body = MODULES
                    .iter()
                    .find(|(n, _)| *n == module)
                    .map(|(_, s)| *s)
                    .ok_or_else(|| {
                        err(format!(
                            "#import {module}: no such module in shaders/shared"
                        ))
                    })?;
                included.push(module.to_string());
                out.push_str(&format!("// ---- module {module} ----\n"));
                self.expand(module, body, out, included, depth + 1)?;
                out.push_str(&format!("// ---- end {module} ----\n"));
            } else {
                out.push_str(line);
                out.push('\n');
            }
        }
        if !conditions.is_empty() {
            return Err(err(format!("{} #if without #endif", conditions.len())));
        }
        Ok(())
    }
}

/// Parses and validates WGSL with naga, returning the module (used by tests and before
/// pipeline creation so a broken shader fails with a readable message).
pub fn validate(name: &str, source: &str) -> Result<naga::Module> {
    Ok(parse_and_validate(name, source)?.0)
}

/// The naga module of `source` and its validation info, or the error naming `name`.
fn parse_and_validate(name: &str, source: &str) -> Result<(naga::Module, naga::valid::ModuleInfo)> {
    let module = naga::front::wgsl::parse_str(source).map_err(|e| Error::Shader {
        name: name.into(),
        message: e.emit_to_string(source),
    })?;
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .map_err(|e| Error::Shader {
        name: name.into(),
        message: e.emit_to_string(source),
    })?;
    Ok((module, info))
}

/// Validates `source` (as [`validate`]) and returns `(group, binding)` of every resource its
/// entry point `main` uses, sorted: what its pipeline layout must bind.
pub fn used_bindings(name: &str, source: &str) -> Result<Vec<(u32, u32)>> {
    let (module, info) = parse_and_validate(name, source)?;
    let entry = module
        .entry_points
        .iter()
        .position(|e| e.name == "main")
        .ok_or_else(|| Error::Shader {
            name: name.into(),
            message: "no entry point named main".into(),
        })?;
    let ep = info.get_entry_point(entry);
    let mut out: Vec<(u32, u32)> = module
        .global_variables
        .iter()
        .filter(|(h, _)| !ep[*h].is_empty())
        .filter_map(|(_, v)| v.binding.as_ref().map(|b| (b.group, b.binding)))
        .collect();
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shared constants have one definition: the generated module. No hand-written WGSL
    /// declares one of them again, every kernel that uses one gets the Rust value, and
    /// `GpuCounters` has a field for each counter index.
    #[test]
    fn shared_constants_are_generated_once_from_rust() {
        let consts = crate::integrators::wavefront::shared_constants();
        for (name, body) in MODULES.iter().chain(KERNELS) {
            for (c, _) in &consts {
                assert!(
                    !body.contains(&format!("const {c}:")),
                    "{name}.wgsl declares {c}, which the generated constants module defines"
                );
            }
        }
        let src = kernel_source("camera_shade").unwrap();
        let module = validate("camera_shade", &src).unwrap();
        for (c, value) in &consts {
            let found = module
                .constants
                .iter()
                .find(|(_, k)| k.name.as_deref() == Some(*c));
            let (_, k) = found.unwrap_or_else(|| panic!("{c} missing from camera_shade"));
            match module.global_expressions[k.init] {
                naga::Expression::Literal(naga::Literal::U32(v)) => assert_eq!(v, *value, "{c}"),
                ref e => panic!("{c}: {e:?}"),
            }
        }
        let counters = crate::gpu::layout::GpuCounters::COUNT as u32;
        for (c, value) in consts.iter().filter(|(c, _)| c.starts_with("COUNT_")) {
            assert!(*value < counters, "{c} = {value} is past GpuCounters");
        }
    }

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

//! The stability suite: every method on every scene of `assets/scenes/`, at 16×16 and max
//! depth 6 on lavapipe (about 3 minutes on 2 cores: one test per scene, two at a time).
//!
//! - No NaN or Inf pixel, ever; NaN/Inf samples screened in the shaders stay below 1e-4 of
//!   the samples.
//! - Unbiased methods converge: the relative MSE (`Image::relmse`, the chart's metric) against
//!   the scene's reference (pt at 4096 spp, or bpt at 1024 where pt misses light) at 4× the
//!   samples is below 0.35× the one at 1×, averaged over 8 seeds. Expected: 0.25 plus the
//!   reference's own error (≤ 1/32 of the 1× renders'); 0.35 leaves room for the noise of the
//!   error estimates themselves. The 1× sample count is 8 spp, more where rare huge samples
//!   dominate at 8 spp (see `base_spp`). The methods that merge (vcm, ppm) are consistent,
//!   not unbiased: their radius shrinks over passes, so a pass's variance grows as i^(1−α)
//!   and the error falls as n^−α (α = 0.75): 4^−0.75 = 0.354 is expected at 4×, below 0.5
//!   is asserted. The reference of sds-caustic is vcm at 1024 passes (its radius by then
//!   0.42 of the first pass's), the only method that samples its caustic well.
//! - Where a method provably cannot render part of a scene, the failure is asserted, so that a
//!   change in behaviour is noticed: at 4× the samples, averaged over the seeds, at least 3
//!   pixels (1 for vpl) brighter than 0.05 in the reference stay below half of it; and so that a
//!   method rendering nothing cannot pass as "missing light", the rest must be rendered: at
//!   most a quarter of the bright pixels dark, and the sum over the pixels that are not dark
//!   within 10% of the reference's:
//!   - `pt` on caustic-point: the caustic under the glass sphere is lit by a point light
//!     through specular surfaces (L S S D E); light sampling is blocked by the glass and BSDF
//!     sampling cannot hit a point.
//!   - `lt` on cornell-specular and caustic-point: the mirror and glass spheres seen by the
//!     camera (… S E) — a light vertex on a specular surface cannot be connected to the
//!     pinhole.
//!   - `vpl` on caustic-point: the caustic seen through the glass sphere (L S S D S S E) — the
//!     camera path stops at its first diffuse vertex behind the glass, where neither light
//!     sampling (blocked by the glass), a VPL (which needs a diffuse vertex before the specular
//!     chain) nor the caustic splats (which reach the camera directly, not through glass)
//!     reach. The caustic seen directly (L S S D E) it renders, with its caustic splats.
//!   - `vpl` on sds-caustic: the same caustic seen through the glass slab in front of the
//!     camera (L S S D S S E).
//! - `lt` on sds-caustic renders nothing, which is asserted (every bright pixel dark): the
//!   camera sees the scene only through a glass slab, and no light vertex can be connected to
//!   the pinhole through it.
//! - Where a method is unbiased but its error is dominated by rare, huge samples at the
//!   suite's budget, that is asserted too (the error does not fall at the 1/n rate: ratio
//!   ≥ 0.35): `vpl` on indirect-room and veach-mis (connections to VPLs close to the shading
//!   point and on glossy plates: the 1/d² and glossy-lobe singularities of the unsampled
//!   connecting edge), `lt` on veach-mis (the small lights' reflections in the
//!   glossy plates, which light tracing reaches only by chance). So that an estimator that
//!   renders nothing, or twice the light, cannot pass as heavy-tailed, its mean over the image
//!   (averaged over the seeds at 4×) must be within 50% of the reference's: at this budget the
//!   rare huge samples have not all averaged in (measured: vpl 0.1% off on indirect-room, 31%
//!   on veach-mis; lt 10% on veach-mis).
//! - `pt` and `bpt` on sds-caustic sample its caustic (seen through the slab) only by camera
//!   paths that reach the small light through the sphere by BSDF sampling (s = 0): at this
//!   budget their error is a few fireflies, and the ratio is whatever the seeds make it
//!   (measured 2227 for pt, 0.045 for bpt); only their image mean (within 50%) is asserted.
//!   So with merging where a 16×16 pass merges with only 256 light subpaths: on
//!   caustic-point vcm and ppm render the caustic seen through the glass sphere
//!   (L_δ S S D S S E, which only merging samples and the bpt reference lacks: at 64×64 and
//!   256 spp vcm has 0.56 in the sphere's middle where bpt has 0.018), in a few large merges
//!   at this size (ratios 1.85 and 0.54); on veach-mis (small bright lights over glossy
//!   plates) vcm 0.77, ppm 1.04; ppm on glossy-corner 0.94 (its merges on the glossy floor
//!   are heavily skewed: tests/merge.rs). Their image means were within 0.4% (vcm) and 31%
//!   (ppm on veach-mis).
//! - Intended bias is measured: clamped `vpl` (clamp 0.1) is darker than unclamped `vpl` with
//!   the same seed by exactly the energy it reports (1e-4 relative), on every scene.

use veach::{Image, Method, RenderConfig, Renderer, Scene, VplOptions};
use veach_tests::{gpu, luminance};

const SCENES: [&str; 8] = [
    "cornell-box",
    "cornell-specular",
    "caustic-point",
    "indirect-room",
    "veach-mis",
    "glossy-corner",
    "furnace",
    "sds-caustic",
];

const METHODS: [Method; 6] = Method::ALL;

/// (method, scene, dark pixels at least) of the methods that cannot render part of a scene
/// (see the module docs).
const MISSES_LIGHT: [(Method, &str, usize); 5] = [
    (Method::Pt, "caustic-point", 3),
    (Method::Lt, "cornell-specular", 3),
    (Method::Lt, "caustic-point", 3),
    (Method::Vpl, "caustic-point", 1),
    (Method::Vpl, "sds-caustic", 1),
];

/// (method, scene) pairs that render nothing of the scene (see the module docs).
const RENDERS_NOTHING: [(Method, &str); 1] = [(Method::Lt, "sds-caustic")];

/// (method, scene) pairs whose error is dominated by rare, huge samples at this budget, so
/// that it does not fall at the 1/n rate (see the module docs).
const HEAVY_TAILED: [(Method, &str); 3] = [
    (Method::Vpl, "indirect-room"),
    (Method::Vpl, "veach-mis"),
    (Method::Lt, "veach-mis"),
];

/// (method, scene) pairs whose error at this budget is a few fireflies, so that its ratio
/// is whatever the seeds' fireflies make it (see the module docs).
const FIREFLIES: [(Method, &str); 7] = [
    (Method::Pt, "sds-caustic"),
    (Method::Bpt, "sds-caustic"),
    (Method::Vcm, "caustic-point"),
    (Method::Vcm, "veach-mis"),
    (Method::Ppm, "caustic-point"),
    (Method::Ppm, "glossy-corner"),
    (Method::Ppm, "veach-mis"),
];

/// The reference of each scene: the method that renders all of it best, and its spp.
fn reference_of(scene: &str) -> (Method, u32) {
    match scene {
        "caustic-point" | "indirect-room" | "cornell-specular" => (Method::Bpt, 1024),
        // Only merging samples the caustic seen through the slab well.
        "sds-caustic" => (Method::Vcm, 1024),
        _ => (Method::Pt, 4096),
    }
}

/// Samples per pixel of the 1× renders: more where rare, huge samples dominate the error at
/// 8 spp — the path tracer on indirect-room (camera → wall → the light's lit patch), and on
/// veach-mis the small, very bright lights (a 16×16 pixel that a light covers by 1% sees it
/// in one sample of a hundred, 10⁴ times brighter than the pixel's mean).
fn base_spp(method: Method, scene: &str) -> u32 {
    match (method, scene) {
        (Method::Pt, "indirect-room") | (Method::Pt, "veach-mis") => 64,
        (Method::Bpt, "veach-mis") => 32,
        _ => 8,
    }
}

const SIZE: u32 = 16;
const SEEDS: u32 = 8;
const DEPTH: u32 = 6;

/// `method` at `spp` with `seed`, with independent samples: the suite's ratios are Monte
/// Carlo's 1/n rate (the sobol sampler's error falls faster where it stratifies, 8 spp are
/// already far below independent's, and what is left at 4× is the rare samples: vpl on the
/// Cornell box fell to 0.38 of independent's error at 8 spp and its ratio was 0.61).
fn config(method: Method, spp: u32, seed: u32) -> RenderConfig {
    RenderConfig {
        method,
        width: SIZE,
        height: SIZE,
        spp,
        max_depth: DEPTH,
        seed,
        vpl: VplOptions {
            count: 32,
            clamp: None,
            ..Default::default()
        },
        sampler: veach::Sampler::Independent,
        ..Default::default()
    }
}

fn checked(r: &Renderer, cfg: &RenderConfig, what: &str) -> veach::RenderOutput {
    let out = r.render(cfg).unwrap();
    assert_eq!(
        out.film.mean.non_finite_pixels(),
        0,
        "{what}: NaN/Inf pixels"
    );
    let samples = u64::from(cfg.spp) * u64::from(SIZE * SIZE);
    assert!(
        out.stats.nan_samples_discarded * 10_000 <= samples,
        "{what}: {} NaN/Inf samples discarded of {samples}",
        out.stats.nan_samples_discarded
    );
    out
}

fn load(name: &str) -> Scene {
    Scene::from_gltf(format!(
        "{}/../assets/scenes/{name}.gltf",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

/// Pixels (luminance) where `img` is below half of a reference brighter than 0.05: where a
/// method misses light that the reference has.
fn dark_pixels(img: &[[f64; 3]], reference: &Image) -> usize {
    img.iter()
        .zip(&reference.pixels)
        .filter(|(a, b)| {
            let r = luminance(&b.map(f64::from));
            r > 0.05 && luminance(a) < 0.5 * r
        })
        .count()
}

/// Every method on scene `name`: finite, converging or failing as documented (module docs).
/// One test per scene, so that the test harness runs two scenes at once.
fn every_method_is_finite_converges_or_fails_as_documented(name: &str) {
    let mut report = Vec::new();
    let mut problems = Vec::new();
    {
        let scene = load(name);
        let r = Renderer::new(gpu(), &scene).unwrap();
        let (ref_method, ref_spp) = reference_of(name);
        let reference: Image = checked(&r, &config(ref_method, ref_spp, 77_777), name)
            .film
            .mean;
        for method in METHODS {
            let what = format!("{method} on {name}");
            let spp = base_spp(method, name);
            let (mut one, mut four) = (0.0, 0.0);
            let mut mean = vec![[0.0f64; 3]; (SIZE * SIZE) as usize];
            for seed in 0..SEEDS {
                one += checked(&r, &config(method, spp, seed), &what)
                    .film
                    .mean
                    .relmse(&reference)
                    .unwrap();
                let long = checked(&r, &config(method, 4 * spp, 100 + seed), &what)
                    .film
                    .mean;
                four += long.relmse(&reference).unwrap();
                for (m, p) in mean.iter_mut().zip(&long.pixels) {
                    for c in 0..3 {
                        m[c] += f64::from(p[c]) / f64::from(SEEDS);
                    }
                }
            }
            let ratio = four / one.max(1e-30);
            let dark = dark_pixels(&mean, &reference);
            let bright = reference
                .pixels
                .iter()
                .filter(|p| luminance(&p.map(f64::from)) > 0.05)
                .count();
            // Luminance sums over the pixels that are not dark, and over the whole image.
            let (mut lit, mut lit_ref, mut all, mut all_ref) = (0.0, 0.0, 0.0, 0.0);
            for (a, b) in mean.iter().zip(&reference.pixels) {
                let (la, lb) = (luminance(a), luminance(&b.map(f64::from)));
                all += la;
                all_ref += lb;
                if !(lb > 0.05 && la < 0.5 * lb) {
                    lit += la;
                    lit_ref += lb;
                }
            }
            let lit_error = (lit / lit_ref.max(1e-30) - 1.0).abs();
            let mean_error = (all / all_ref.max(1e-30) - 1.0).abs();
            let min_dark = MISSES_LIGHT
                .iter()
                .find(|(m, s, _)| *m == method && *s == name)
                .map(|e| e.2);
            let misses = min_dark.is_some();
            let heavy = HEAVY_TAILED.contains(&(method, name));
            let fireflies = FIREFLIES.contains(&(method, name));
            report.push(format!(
                "{what:<28} relMSE {spp} spp {:.3e}, {} spp {:.3e}, ratio {ratio:.3}, dark pixels {dark} of {bright}, lit pixels off by {lit_error:.3}, image mean off by {mean_error:.3}{}",
                one / f64::from(SEEDS),
                4 * spp,
                four / f64::from(SEEDS),
                if misses {
                    " (documented: misses light)"
                } else if heavy {
                    " (documented: heavy-tailed)"
                } else if fireflies {
                    " (documented: fireflies)"
                } else {
                    ""
                }
            ));
            if let Some(min_dark) = min_dark {
                if dark < min_dark {
                    problems.push(format!(
                        "{what}: documented to miss light, but only {dark} pixels are dark"
                    ));
                }
                if dark * 4 > bright || lit_error > 0.1 {
                    problems.push(format!(
                        "{what}: misses more than documented: {dark} of {bright} bright pixels dark, the others off by {lit_error:.3}"
                    ));
                }
            }
            if heavy && ratio < 0.35 {
                problems.push(format!(
                    "{what}: documented as heavy-tailed, but its error fell at the 1/n rate (ratio {ratio:.3})"
                ));
            }
            if (heavy || fireflies) && mean_error > 0.5 {
                problems.push(format!(
                    "{what}: documented as heavy-tailed, but its image mean is off by {mean_error:.3}"
                ));
            }
            let nothing = RENDERS_NOTHING.contains(&(method, name));
            if nothing && dark < bright {
                problems.push(format!(
                    "{what}: documented to render nothing, but {} of {bright} bright pixels are lit",
                    bright - dark
                ));
            }
            // Merging's error falls as n^−α (α = 0.75: the radius shrinks as the passes go
            // on, so each pass's variance grows as i^(1−α)): 4^−0.75 = 0.354 at 4×.
            let limit = if method.merges() { 0.5 } else { 0.35 };
            if !misses && !heavy && !fireflies && !nothing && ratio >= limit {
                problems.push(format!(
                    "{what}: the relMSE at 4x the samples is {ratio:.3}x the relMSE at 1x"
                ));
            }
        }
        // Clamped VPL: the reported energy is the darkening.
        let unclamped = checked(&r, &config(Method::Vpl, 8, 5), name);
        let mut cfg = config(Method::Vpl, 8, 5);
        cfg.vpl.clamp = Some(0.1);
        let clamped = checked(&r, &cfg, name);
        let sum = |i: &Image| -> f64 { i.pixels.iter().flatten().map(|&v| f64::from(v)).sum() };
        let darkening = 1.0 - sum(&clamped.film.mean) / sum(&unclamped.film.mean).max(1e-30);
        let f = clamped.stats.vpl_clamped_energy;
        report.push(format!(
            "clamped vpl on {name:<17} reports {f:.4} removed, darker by {darkening:.4}"
        ));
        if (darkening - f).abs() > 1e-4 * f + 1e-6 {
            problems.push(format!(
                "clamped vpl on {name}: reports {f}, darker by {darkening}"
            ));
        }
    }
    for line in &report {
        eprintln!("{line}");
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

macro_rules! scene_tests {
    ($($test:ident: $name:literal,)*) => {
        $(
            #[test]
            fn $test() {
                every_method_is_finite_converges_or_fails_as_documented($name);
            }
        )*
        #[test]
        fn every_scene_has_its_test() {
            assert_eq!([$($name),*], SCENES);
        }
    };
}

scene_tests! {
    cornell_box: "cornell-box",
    cornell_specular: "cornell-specular",
    caustic_point: "caustic-point",
    indirect_room: "indirect-room",
    veach_mis: "veach-mis",
    glossy_corner: "glossy-corner",
    furnace: "furnace",
    sds_caustic: "sds-caustic",
}

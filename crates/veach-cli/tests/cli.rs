//! The `veach` binary on bad input: a clear message and a non-zero exit, never a panic.

use std::process::Command;

fn veach(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_veach"))
        .args(args)
        .output()
        .expect("run veach");
    let text =
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    assert!(
        !text.contains("panicked"),
        "veach {args:?} panicked: {text}"
    );
    (out.status.code().unwrap_or(-1), text)
}

fn tmp(name: &str) -> String {
    let dir = std::env::temp_dir().join(format!("veach-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name).to_string_lossy().into_owned()
}

#[test]
fn unknown_method_is_rejected_naming_the_methods() {
    let (code, text) = veach(&["render", "--method", "magic", "-o", &tmp("a.png")]);
    assert_ne!(code, 0);
    assert!(
        text.contains("unknown method") && text.contains("pt"),
        "{text}"
    );
}

#[test]
fn zero_and_negative_sizes_are_rejected() {
    let (code, text) = veach(&["render", "--width", "0", "-o", &tmp("b.png")]);
    assert_ne!(code, 0);
    assert!(text.contains("width"), "{text}");
    let (code, text) = veach(&["render", "--height", "-4", "-o", &tmp("c.png")]);
    assert_ne!(code, 0);
    assert!(text.contains("height") || text.contains("-4"), "{text}");
    let (code, _) = veach(&["render", "--spp", "0", "-o", &tmp("d.png")]);
    assert_ne!(code, 0);
}

#[test]
fn unwritable_output_fails_before_rendering() {
    let (code, text) = veach(&["render", "-o", "/nonexistent-dir/x/out.png"]);
    assert_ne!(code, 0);
    assert!(
        text.contains("cannot write") && text.contains("/nonexistent-dir/x/out.png"),
        "{text}"
    );
    let (code, text) = veach(&["render", "-o", &tmp("out.jpg")]);
    assert_ne!(code, 0);
    assert!(text.contains(".exr or .png"), "{text}");
}

#[test]
fn missing_scene_file_names_the_file() {
    let (code, text) = veach(&["render", "/no/such/scene.gltf", "-o", &tmp("e.png")]);
    assert_ne!(code, 0);
    assert!(text.contains("/no/such/scene.gltf"), "{text}");
}

#[test]
fn a_scene_without_emitters_warns_and_renders_black() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/triangle.glb");
    let out = tmp("black.exr");
    let stats = tmp("black.json");
    let (code, text) = veach(&[
        "render", scene, "-o", &out, "--spp", "1", "--width", "8", "--height", "8", "--stats",
        &stats,
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("no emitters"), "{text}");
    let img = veach::Image::load_exr(&out).unwrap();
    assert!(img.pixels.iter().all(|p| *p == [0.0; 3]));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    for key in [
        "method",
        "width",
        "height",
        "spp",
        "max_depth",
        "seed",
        "wall_s",
        "render_s",
        "paths_per_s",
        "rays",
        "rays_per_s",
        "nan_pixels",
        "adapter",
    ] {
        assert!(j.get(key).is_some(), "stats JSON lacks {key}: {j}");
    }
    assert!(j["rays"].get("extension").is_some() && j["rays"].get("shadow").is_some());
}

#[test]
fn default_scene_renders_to_png_and_exr() {
    for name in ["default.png", "default.exr"] {
        let out = tmp(name);
        let (code, text) = veach(&[
            "render", "-o", &out, "--spp", "2", "--width", "16", "--height", "16",
        ]);
        assert_eq!(code, 0, "{text}");
        assert!(std::fs::metadata(&out).unwrap().len() > 0);
    }
    let img = veach::Image::load_exr(tmp("default.exr")).unwrap();
    assert_eq!((img.width, img.height), (16, 16));
    assert!(img.mean() > 0.01);
}

/// `--method vpl` with `--vpls` and `--clamp` renders and reports the clamped-away energy.
#[test]
fn vpl_with_clamping_reports_the_energy_removed() {
    let out = tmp("vpl.exr");
    let stats = tmp("vpl.json");
    let (code, text) = veach(&[
        "render", "-o", &out, "--method", "vpl", "--vpls", "32", "--clamp", "0.05", "--spp", "2",
        "--width", "16", "--height", "16", "--stats", &stats,
    ]);
    assert_eq!(code, 0, "{text}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let vpl = &j["vpl"];
    assert_eq!(vpl["light_paths_per_pass"], 32, "{j}");
    assert!(vpl["virtual_point_lights"].as_u64().unwrap() > 32, "{j}");
    let f = vpl["clamped_energy_fraction"].as_f64().unwrap();
    assert!(f > 0.0 && f < 1.0, "{j}");
    let (code, text) = veach(&["render", "-o", &out, "--clamp", "1", "--spp", "1"]);
    assert_ne!(code, 0);
    assert!(text.contains("--method vpl"), "{text}");
}

/// `veach converge` writes the CSV, the chart, each method's EXR, the equal-time picture and
/// the summary; rendering its own reference when none is given, and checking a given one's
/// size.
#[test]
fn converge_writes_csv_chart_images_and_summary() {
    let dir = tmp("converge");
    let _ = std::fs::remove_dir_all(&dir);
    let (code, text) = veach(&[
        "converge",
        "--methods",
        "pt,bpt,vpl",
        "--budget",
        "0.4",
        "--width",
        "16",
        "--height",
        "16",
        "--max-depth",
        "4",
        "--vpls",
        "16",
        "--reference-multiple",
        "2",
        "--out",
        &dir,
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("no --reference: rendering one with bpt"),
        "{text}"
    );
    for f in [
        "convergence.csv",
        "convergence.png",
        "equal-time.png",
        "summary.json",
        "reference.exr",
        "pt.exr",
        "bpt.exr",
        "vpl.exr",
    ] {
        let p = std::path::Path::new(&dir).join(f);
        assert!(
            std::fs::metadata(&p).map(|m| m.len() > 0).unwrap_or(false),
            "{} missing",
            p.display()
        );
    }
    let csv = std::fs::read_to_string(format!("{dir}/convergence.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("scene,method,seconds,spp,rmse,relmse,clamped_energy")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    for m in ["pt", "bpt", "vpl"] {
        let r: Vec<_> = rows.iter().filter(|r| r[1] == m).collect();
        assert!(r.len() >= 2, "{m}: {} rows", r.len());
        let secs: Vec<f64> = r.iter().map(|r| r[2].parse().unwrap()).collect();
        assert!(
            secs.windows(2).all(|w| w[0] < w[1]),
            "{m}: times not increasing"
        );
        assert!(r.iter().all(|r| r[5].parse::<f64>().unwrap().is_finite()));
        assert_eq!(r[0][6].is_empty(), m != "vpl");
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{dir}/summary.json")).unwrap())
            .unwrap();
    assert!(j["final"]["bpt"]["relmse"].as_f64().unwrap() > 0.0, "{j}");
    let chart = veach_png_size(&format!("{dir}/convergence.png"));
    assert_eq!(chart, (960, 640));
    // A given reference of another size is rejected before rendering.
    let (code, text) = veach(&[
        "converge",
        "--reference",
        &format!("{dir}/reference.exr"),
        "--width",
        "8",
        "--budget",
        "0.1",
        "--out",
        &dir,
    ]);
    assert_ne!(code, 0);
    assert!(text.contains("must match"), "{text}");
}

/// Width and height of a PNG, from its IHDR chunk.
fn veach_png_size(path: &str) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[1..4], b"PNG");
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

#[test]
fn info_prints_adapter_and_scene_counts() {
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/scenes/cornell-box.gltf"
    );
    let (code, text) = veach(&["info", scene]);
    assert_eq!(code, 0, "{text}");
    for key in [
        "adapter:",
        "backend:",
        "max_storage_buffer_binding_size",
        "triangles",
        "degenerate dropped",
        "materials",
        "emissive triangles",
        "punctual lights",
        "camera",
        "nodes",
        "depth",
        "SAH cost",
        "build time",
    ] {
        assert!(text.contains(key), "info lacks {key}: {text}");
    }
}

/// The environment flags: the unlit triangle under `--background` is lit (its image is not
/// black, the stats report the scene's bytes), and under a one-texel `--environment` EXR of the
/// same radiance with `--environment-strength 2` twice as bright (the same seed and the same
/// distribution: the same samples, so twice to rounding);
/// a malformed `--background`, an unreadable map and a strength without an environment are
/// errors naming the flag or the file.
#[test]
fn environment_flags_light_a_scene_and_bad_values_are_errors() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/triangle.glb");
    let (out, stats) = (tmp("sky.exr"), tmp("sky.json"));
    let base = [
        "render", scene, "--spp", "2", "--width", "8", "--height", "8",
    ];
    let run = |extra: &[&str], out: &str| {
        let mut args: Vec<&str> = base.to_vec();
        args.extend_from_slice(&["-o", out]);
        args.extend_from_slice(extra);
        veach(&args)
    };
    let (code, text) = run(&["--background", "0.5,0.5,0.5", "--stats", &stats], &out);
    assert_eq!(code, 0, "{text}");
    assert!(!text.contains("no emitters"), "{text}");
    let sky = veach::Image::load_exr(&out).unwrap();
    assert!(sky.mean() > 0.1, "{}", sky.mean());
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert!(j["memory"]["scene_bytes"].as_u64().unwrap() > 0, "{j}");
    // The same sky as a map file, at twice the strength.
    let map = tmp("map.exr");
    let mut img = veach::Image::new(1, 1);
    img.pixels = vec![[0.5; 3]];
    img.save_exr(std::path::Path::new(&map)).unwrap();
    let out2 = tmp("sky2.exr");
    let (code, text) = run(
        &["--environment", &map, "--environment-strength", "2"],
        &out2,
    );
    assert_eq!(code, 0, "{text}");
    let twice = veach::Image::load_exr(&out2).unwrap();
    let ratio = twice.mean() / sky.mean();
    assert!((ratio - 2.0).abs() < 1e-3, "{ratio}");
    for (extra, needle) in [
        (&["--background", "1,2"][..], "--background"),
        (&["--environment", "/nonexistent/map.exr"][..], "map.exr"),
        (&["--environment-strength", "3"][..], "--environment"),
    ] {
        let (code, text) = run(extra, &tmp("bad.exr"));
        assert_ne!(code, 0, "{extra:?}: {text}");
        assert!(text.contains(needle), "{extra:?}: {text}");
    }
}

/// A one-triangle emitter (double-sided, radiance 1) at the origin facing +Z, and two cameras
/// three units in front of it: "front" looking at it (aspectRatio 2) and "away" turned round
/// (sees nothing). The buffer is a file beside the document.
fn two_camera_scene() -> String {
    let dir = tmp("cams");
    std::fs::create_dir_all(&dir).unwrap();
    let bin = f32_bytes(&[[-1.0f32, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]]);
    std::fs::write(format!("{dir}/tri.bin"), &bin).unwrap();
    let gltf = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,1,2]}],
        "nodes":[{"mesh":0},{"name":"front node","camera":0,"translation":[0,0,3]},
                 {"camera":1,"translation":[0,0,3],"rotation":[0,1,0,0]}],
        "cameras":[{"name":"front","type":"perspective","perspective":{"yfov":0.8,"aspectRatio":2.0,"znear":0.01}},
                   {"name":"away","type":"perspective","perspective":{"yfov":0.8,"znear":0.01}}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0},"material":0}]}],
        "materials":[{"emissiveFactor":[1,1,1],"doubleSided":true}],
        "buffers":[{"byteLength":36,"uri":"tri.bin"}],
        "bufferViews":[{"buffer":0,"byteLength":36}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[-1,-1,0],"max":[1,1,0]}]}"#;
    let path = format!("{dir}/cams.gltf");
    std::fs::write(&path, gltf).unwrap();
    path
}

/// Cameras: `--camera` picks a glTF camera by index or by name (the default is the first),
/// `--look-from/--look-at` place one, `--fov` widens it, and a wrong name is an error that
/// lists the file's cameras; a camera whose aspectRatio differs from the image's gets one note,
/// which `--quiet` leaves out; `veach info` lists the cameras.
#[test]
fn cameras_are_picked_by_name_or_index_and_placed_by_flags() {
    let scene = two_camera_scene();
    let render = |extra: &[&str]| {
        let out = tmp(&format!(
            "cam{}.exr",
            extra.join("_").replace(['/', ',', '.'], "-")
        ));
        let mut args = vec![
            "render",
            &scene,
            "-o",
            &out,
            "--spp",
            "1",
            "--width",
            "16",
            "--height",
            "16",
            "--max-depth",
            "1",
        ];
        args.extend_from_slice(extra);
        let (code, text) = veach(&args);
        assert_eq!(code, 0, "{extra:?}: {text}");
        (veach::Image::load_exr(&out).unwrap().mean(), text)
    };
    let (front, text) = render(&[]);
    assert!(front > 0.05, "{front}");
    assert!(text.contains("aspectRatio 2"), "{text}");
    assert_eq!(render(&["--camera", "0"]).0, front);
    assert_eq!(render(&["--camera", "front"]).0, front);
    assert_eq!(render(&["--camera", "1"]).0, 0.0);
    assert_eq!(render(&["--camera", "away"]).0, 0.0);
    let (quiet, text) = render(&["--quiet"]);
    assert_eq!(quiet, front);
    assert!(
        !text.contains("aspectRatio") && !text.contains("spp"),
        "{text}"
    );
    // From farther away the triangle covers less of the image; a wider view, less still.
    let far = render(&["--look-from", "0,0,6", "--look-at", "0,0,0"]).0;
    assert!(far > 0.0 && far < 0.6 * front, "{far} vs {front}");
    let wide = render(&["--look-from", "0,0,6", "--look-at", "0,0,0", "--fov", "90"]).0;
    assert!(wide > 0.0 && wide < 0.8 * far, "{wide} vs {far}");
    for (extra, needle) in [
        (&["--camera", "side"][..], "\"front\""),
        (&["--fov", "0"][..], "--fov"),
        (
            &["--look-from", "0,0,1", "--look-at", "0,0,1"][..],
            "same point",
        ),
        (
            &["--look-from", "0,1,0", "--look-at", "0,0,0"][..],
            "parallel",
        ),
    ] {
        let (code, text) = veach(
            &["render", &scene, "-o", &tmp("camerr.exr"), "--spp", "1"]
                .iter()
                .copied()
                .chain(extra.iter().copied())
                .collect::<Vec<_>>(),
        );
        assert_ne!(code, 0, "{extra:?}");
        assert!(text.contains(needle), "{extra:?}: {text}");
    }
    let (code, text) = veach(&["info", &scene]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("cameras                2") && text.contains("\"away\""),
        "{text}"
    );
}

/// A quiet, honest terminal: without XDG_RUNTIME_DIR in the environment (as on a headless
/// machine) a render prints no "XDG_RUNTIME_DIR" error; `--quiet` prints nothing at all on a
/// clean render; `--json-progress` prints one JSON line per pass on standard output, its pass
/// count rising to the spp, then a "done" line.
#[test]
fn the_terminal_stays_quiet_and_progress_can_be_json() {
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_veach"))
            .args(args)
            .env_remove("XDG_RUNTIME_DIR")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        (
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let base = ["render", "--spp", "3", "--width", "8", "--height", "8"];
    let with = |extra: &[&str], out: &str| {
        let mut a: Vec<&str> = base.to_vec();
        a.extend_from_slice(&["-o", out]);
        a.extend_from_slice(extra);
        run(&a)
    };
    let (_, err) = with(&[], &tmp("q1.png"));
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
    let (out, err) = with(&["--quiet"], &tmp("q2.png"));
    assert!(err.trim().is_empty() && out.trim().is_empty(), "{out}{err}");
    let (out, _) = with(&["--json-progress"], &tmp("q3.png"));
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect();
    assert_eq!(lines.len(), 4, "{out}");
    for (k, l) in lines[..3].iter().enumerate() {
        assert_eq!(l["event"], "progress");
        assert_eq!(l["passes"], k as u64 + 1);
        assert_eq!(l["passes_total"], 3);
    }
    assert_eq!(lines[3]["event"], "done");
    assert_eq!(lines[3]["spp"], 3);
}

/// `veach info --strict` refuses a file that breaks the glTF schema but can be read (here an
/// empty `scenes` array, with a POSITION accessor without min/max), naming the violation;
/// without it the file is listed with the warning.
#[test]
fn info_strict_refuses_schema_violations() {
    let dir = tmp("strict");
    std::fs::create_dir_all(&dir).unwrap();
    let bin = f32_bytes(&[[0.0f32, 0.0, -2.0], [1.0, 0.0, -2.0], [0.0, 1.0, -2.0]]);
    std::fs::write(format!("{dir}/t.bin"), &bin).unwrap();
    let path = format!("{dir}/t.gltf");
    std::fs::write(
        &path,
        r#"{"asset":{"version":"2.0"},"scenes":[],"nodes":[{"mesh":0}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
        "buffers":[{"byteLength":36,"uri":"t.bin"}],"bufferViews":[{"buffer":0,"byteLength":36}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}]}"#,
    )
    .unwrap();
    let (code, text) = veach(&["info", &path]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("warning") && text.contains("`scenes` is an empty array"),
        "{text}"
    );
    let (code, text) = veach(&["info", "--strict", &path]);
    assert_ne!(code, 0, "{text}");
    assert!(
        text.contains("--strict") && text.contains("scenes") && text.contains("min/max"),
        "{text}"
    );
}

/// Little-endian bytes of `values` (a glTF buffer's contents).
fn f32_bytes<const N: usize>(values: &[[f32; N]]) -> Vec<u8> {
    values
        .iter()
        .flatten()
        .flat_map(|x| x.to_le_bytes())
        .collect()
}

/// `veach render --part I/N` slices merged by `veach merge` give the one-process EXR byte for
/// byte, AOVs included (pt: the film's sums are exact fixed point); slices of another seed or
/// with overlapping passes are refused naming why, and the flags' misuse is an error.
#[test]
fn split_renders_merge_into_the_one_process_image() {
    let base = [
        "render",
        "--width",
        "16",
        "--height",
        "12",
        "--spp",
        "8",
        "--max-depth",
        "4",
    ];
    let run = |extra: &[&str]| {
        let args: Vec<&str> = base.iter().chain(extra).copied().collect();
        veach(&args)
    };
    let (full, a, b) = (
        tmp("split-full.exr"),
        tmp("split-a.vfilm"),
        tmp("split-b.vfilm"),
    );
    let (code, text) = run(&["--aovs", "all", "-o", &full]);
    assert_eq!(code, 0, "{text}");
    for (part, out) in [("0/2", &a), ("1/2", &b)] {
        let (code, text) = run(&["--aovs", "all", "--part", part, "-o", out, "--quiet"]);
        assert_eq!(code, 0, "{text}");
    }
    let merged = tmp("split-merged.exr");
    let (code, text) = veach(&["merge", &b, &a, "--aovs", "all", "-o", &merged]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("passes 0..8"), "{text}");
    assert!(
        std::fs::read(&full).unwrap() == std::fs::read(&merged).unwrap(),
        "merged image differs"
    );

    let (other, overlap) = (tmp("split-seed.vfilm"), tmp("split-overlap.vfilm"));
    let (code, text) = run(&[
        "--aovs", "all", "--seed", "3", "--passes", "4..8", "-o", &other,
    ]);
    assert_eq!(code, 0, "{text}");
    let (code, text) = veach(&["merge", &a, &other, "-o", &tmp("x.exr")]);
    assert_ne!(code, 0);
    assert!(text.contains("seed: 0 against 3"), "{text}");
    let (code, text) = run(&["--aovs", "all", "--passes", "3..5", "-o", &overlap]);
    assert_eq!(code, 0, "{text}");
    let (code, text) = veach(&["merge", &a, &overlap, "-o", &tmp("x.exr")]);
    assert_ne!(code, 0);
    assert!(text.contains("overlap") && text.contains("3..4"), "{text}");

    for (extra, says) in [
        (&["--part", "0/2", "-o", "x.exr"][..], ".vfilm"),
        (&["--part", "2/2", "-o", "x.vfilm"][..], "I/N"),
        (&["--passes", "5..5", "-o", "x.vfilm"][..], "empty"),
        (&["--aovs", "albedo", "-o", "x.png"][..], ".exr"),
        (&["--aovs", "colour", "-o", "x.exr"][..], "unknown AOV"),
        (
            &["--aovs", "albedo", "--method", "lt", "-o", "x.exr"][..],
            "light tracing",
        ),
    ] {
        let (code, text) = run(extra);
        assert_ne!(code, 0, "{extra:?}");
        assert!(text.contains(says), "{extra:?}: {text}");
    }
}

/// `--plan`: cpu renders on a device per core, wavefront on one, and both give the same pt
/// image byte for byte (the same passes, exact fixed-point sums); the plan and the device
/// count are in the stats; an unknown plan is an error naming the plans.
#[test]
fn execution_plans_render_the_same_image() {
    let mut images = Vec::new();
    for plan in ["wavefront", "cpu"] {
        let (out, stats) = (
            tmp(&format!("plan-{plan}.exr")),
            tmp(&format!("plan-{plan}.json")),
        );
        let (code, text) = veach(&[
            "render",
            "--plan",
            plan,
            "--width",
            "16",
            "--height",
            "16",
            "--spp",
            "5",
            "--max-depth",
            "4",
            "-o",
            &out,
            "--stats",
            &stats,
            "--quiet",
        ]);
        assert_eq!(code, 0, "{text}");
        let j: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        assert_eq!(j["plan"], plan, "{j}");
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let devices = if plan == "cpu" { cores } else { 1 };
        assert_eq!(j["devices"], devices, "{j}");
        assert_eq!(j["spp"], 5, "{j}");
        images.push(std::fs::read(&out).unwrap());
    }
    assert!(images[0] == images[1], "the plans' images differ");
    let (code, text) = veach(&["render", "--plan", "megakernel", "-o", &tmp("x.png")]);
    assert_ne!(code, 0);
    assert!(text.contains("wavefront") && text.contains("cpu"), "{text}");
}

/// The sampler is sobol unless `--sampler` says otherwise, and the stats name it; writing the
/// variance AOV under sobol (where it usually overestimates the error) prints a note; an
/// unknown sampler is an error naming both.
#[test]
fn the_sampler_is_sobol_by_default_and_the_stats_name_it() {
    let (out, stats) = (tmp("sampler.exr"), tmp("sampler.json"));
    for (extra, expected, note) in [
        (&[][..], "sobol", false),
        (&["--aovs", "variance"][..], "sobol", true),
        (
            &["--aovs", "variance", "--sampler", "independent"][..],
            "independent",
            false,
        ),
    ] {
        let mut args = vec![
            "render", "-o", &out, "--spp", "1", "--width", "8", "--height", "8", "--stats", &stats,
        ];
        args.extend_from_slice(extra);
        let (code, text) = veach(&args);
        assert_eq!(code, 0, "{extra:?}: {text}");
        let j: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        assert_eq!(j["sampler"], expected, "{extra:?}");
        assert_eq!(text.contains("overestimates"), note, "{extra:?}: {text}");
    }
    let (code, text) = veach(&["render", "-o", &out, "--sampler", "halton"]);
    assert_ne!(code, 0);
    assert!(
        text.contains("independent") && text.contains("sobol"),
        "{text}"
    );
}

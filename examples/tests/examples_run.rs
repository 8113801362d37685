//! Every example runs, at a tiny size, on the CI's adapter (lavapipe).

use std::process::Command;

fn run(bin: &str, args: &[&str]) {
    let dir = std::env::temp_dir().join(format!("veach-examples-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = Command::new(bin)
        .args(args)
        .current_dir(&dir)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{bin} {args:?} failed: {text}");
}

#[test]
fn render_gltf_example_runs() {
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenes/cornell-box.gltf"
    );
    run(
        env!("CARGO_BIN_EXE_render_gltf"),
        &[scene, "out.exr", "16", "2"],
    );
}

#[test]
fn bring_your_own_device_example_runs() {
    run(
        env!("CARGO_BIN_EXE_bring_your_own_device"),
        &["byod.png", "16"],
    );
}

#[test]
fn scene_in_code_example_runs() {
    run(env!("CARGO_BIN_EXE_scene_in_code"), &["code.png", "16"]);
}

#[test]
fn progressive_example_runs() {
    run(env!("CARGO_BIN_EXE_progressive"), &["0.2", "16"]);
}

#[test]
fn aovs_example_runs() {
    run(
        env!("CARGO_BIN_EXE_aovs"),
        &[
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../assets/scenes/cornell-specular.gltf"
            ),
            "aovs.exr",
            "16",
            "2",
            "aovs.png",
        ],
    );
}

/// The live viewer in a window under Xvfb (Mesa's X11 surface on lavapipe): it presents its
/// frames without error while the camera orbits (set_camera every frame) and the method
/// changes (set_method every frame), and saves what the window shows.
#[test]
fn viewer_presents_frames_under_xvfb() {
    let xvfb = Command::new("sh")
        .args(["-c", "command -v xvfb-run"])
        .output()
        .unwrap();
    assert!(
        xvfb.status.success(),
        "xvfb-run is missing: scripts/setup.sh installs it (Debian's xvfb package)"
    );
    let dir = std::env::temp_dir().join(format!("veach-viewer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let shot = dir.join("viewer.png");
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 320x240x24"])
        .arg(env!("CARGO_BIN_EXE_viewer"))
        .args([
            "--frames",
            "6",
            "--orbit",
            "--cycle-methods",
            "--size",
            "48x32",
        ])
        .arg("--screenshot")
        .arg(&shot)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "viewer failed: {text}");
    assert!(text.contains("presented 6 frames"), "{text}");
    let png = std::fs::read(&shot).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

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

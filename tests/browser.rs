//! The browser build (examples/web) against the native library: headless Chromium renders the
//! Cornell box on WebGPU (SwiftShader, Chromium's software adapter: no f32 atomics, so the
//! compare-exchange splats run for real) through the page's test mode, and the image is
//! z-tested against a lavapipe render of the same settings with another seed.
//!
//! Needs `chromium` and the built page (`examples/web/build.sh`; `scripts/test.sh` runs it);
//! without them the test fails and says so, unless `VEACH_SKIP_BROWSER=1`.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use veach::{Method, RenderConfig, Renderer};

/// The repository's root: the test serves it, so that the page (examples/web) can fetch the
/// scenes of assets/.
fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn web_dir() -> PathBuf {
    repo_root().join("examples/web")
}

/// Serves `root`'s examples/ and assets/ over HTTP on 127.0.0.1 (a thread per connection)
/// and keeps the body of the latest POST to /result.
fn serve(root: PathBuf) -> (u16, Arc<Mutex<Option<String>>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let result = Arc::new(Mutex::new(None));
    let keep = result.clone();
    std::thread::spawn(move || {
        for stream in listener.incoming().flatten() {
            let (root, keep) = (root.clone(), keep.clone());
            std::thread::spawn(move || {
                let _ = answer(stream, &root, &keep);
            });
        }
    });
    (port, result)
}

fn answer(stream: TcpStream, root: &Path, keep: &Mutex<Option<String>>) -> std::io::Result<()> {
    stream.set_read_timeout(Some(Duration::from_secs(30)))?;
    let mut reader = BufReader::new(stream.try_clone()?);
    let mut line = String::new();
    reader.read_line(&mut line)?;
    let mut parts = line.split_whitespace();
    let (method, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or("/"));
    let mut length = 0usize;
    loop {
        let mut h = String::new();
        if reader.read_line(&mut h)? == 0 || h.trim().is_empty() {
            break;
        }
        if let Some((k, v)) = h.split_once(':')
            && k.eq_ignore_ascii_case("content-length")
        {
            length = v.trim().parse().unwrap_or(0);
        }
    }
    let mut out = stream;
    if method == "POST" && target == "/result" && length <= 256 << 20 {
        let mut body = vec![0u8; length];
        reader.read_exact(&mut body)?;
        *keep.lock().unwrap() = Some(String::from_utf8_lossy(&body).into_owned());
        return out.write_all(b"HTTP/1.1 200 OK\r\nContent-Length: 0\r\nConnection: close\r\n\r\n");
    }
    let path = target
        .split('?')
        .next()
        .unwrap_or("/")
        .trim_start_matches('/');
    let path = if path.is_empty() { "index.html" } else { path };
    let file = root.join(path);
    let served = path.starts_with("examples/") || path.starts_with("assets/");
    let body = if !served || path.split('/').any(|c| c == "..") {
        None
    } else {
        std::fs::read(&file).ok()
    };
    let Some(body) = body else {
        return out.write_all(
            b"HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
        );
    };
    let kind = match file.extension().and_then(|e| e.to_str()) {
        Some("html") => "text/html",
        Some("js") => "text/javascript",
        Some("wasm") => "application/wasm",
        _ => "application/octet-stream",
    };
    write!(
        out,
        "HTTP/1.1 200 OK\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    )?;
    out.write_all(&body)
}

/// The page's test-mode render of `method` (32 × 32, depth 4, `spp`) of the built-in Cornell
/// box or of `scene` (a path below the repository's root, fetched by the page as a dropped
/// file's bytes), as its JSON report.
fn browser_render(method: &str, spp: u32, seed: u32, scene: Option<&str>) -> serde_json::Value {
    let (port, result) = serve(repo_root());
    let scene = scene.map_or(String::new(), |s| format!("&scene=/{s}"));
    let profile =
        std::env::temp_dir().join(format!("veach-chromium-{}-{method}", std::process::id()));
    let url = format!(
        "http://127.0.0.1:{port}/examples/web/index.html?test=/result&method={method}&width=32&height=32&depth=4&spp={spp}&seed={seed}{scene}"
    );
    let mut child = Command::new("chromium")
        .args([
            "--headless=new",
            "--enable-unsafe-webgpu",
            "--no-sandbox",
            "--disable-gpu-sandbox",
            "--no-first-run",
            "--disable-dev-shm-usage",
            &format!("--user-data-dir={}", profile.display()),
            &url,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("chromium could not be started (install it: scripts/setup.sh does)");
    let start = Instant::now();
    let body = loop {
        if let Some(b) = result.lock().unwrap().take() {
            break Some(b);
        }
        if start.elapsed() > Duration::from_secs(300) || child.try_wait().ok().flatten().is_some() {
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let _ = child.kill();
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&profile);
    let body = body.unwrap_or_else(|| panic!("{method}: the page posted no result within 300 s"));
    eprintln!(
        "{method}: browser render took {:.1} s",
        start.elapsed().as_secs_f64()
    );
    serde_json::from_str(&body).unwrap()
}

/// lavapipe's render of the browser's settings (32 × 32, depth 4, `spp`), with another seed.
fn native_render(renderer: &Renderer, method: Method, spp: u32) -> veach::RenderOutput {
    renderer
        .render(&RenderConfig {
            method,
            width: 32,
            height: 32,
            spp,
            max_depth: 4,
            seed: 2,
            ..Default::default()
        })
        .unwrap()
}

fn f64s(img: &veach::Image) -> Vec<[f64; 3]> {
    img.pixels.iter().map(|p| p.map(f64::from)).collect()
}

fn triples(v: &serde_json::Value) -> Vec<[f64; 3]> {
    let flat: Vec<f64> = v
        .as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().unwrap_or(f64::NAN))
        .collect();
    flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// pt and bpt in headless Chromium on WebGPU agree with lavapipe's renders of the same
/// settings: 32 × 32, depth 4, 64 samples per pixel, each pixel's mean z-tested with both
/// films' variance of the mean (from 64 independent per-pass estimates of each pixel, so
/// the per-pixel thresholds of `z_test` apply), and the image means within 4σ; no WebGPU
/// error is raised, and the adapter is the browser's. Then a scene fetched as a file's bytes.
#[test]
fn the_browser_build_renders_like_the_native_library() {
    if std::env::var("VEACH_SKIP_BROWSER").is_ok_and(|v| v == "1") {
        eprintln!("skipped: VEACH_SKIP_BROWSER=1");
        return;
    }
    assert!(
        web_dir().join("pkg/veach_web_bg.wasm").exists(),
        "the page is not built: run examples/web/build.sh (scripts/test.sh does)"
    );
    let spp = 64;
    let renderer = Renderer::new(veach_tests::gpu(), &veach_tests::cornell()).unwrap();
    for method in [Method::Pt, Method::Bpt] {
        let report = browser_render(&method.to_string(), spp, 1, None);
        let errors = report["errors"].as_array().cloned().unwrap_or_default();
        assert!(
            errors.is_empty(),
            "{method}: the page reported errors: {errors:?}"
        );
        let adapter = report["adapter"].as_str().unwrap_or("");
        assert!(
            adapter.contains("BrowserWebGpu"),
            "{method}: adapter {adapter}"
        );
        assert_eq!(report["spp"].as_u64(), Some(u64::from(spp)), "{method}");
        eprintln!("{method}: {}", report["bench"].as_str().unwrap_or(""));
        let (web, web_var) = (triples(&report["mean"]), triples(&report["variance"]));
        assert_eq!(web.len(), 32 * 32, "{method}");
        let native = native_render(&renderer, method, spp);
        let (nat, nat_var) = (f64s(&native.film.mean), f64s(&native.film.variance));
        veach_tests::z_test(
            &format!("browser-{method}"),
            &web,
            &web_var,
            &nat,
            &nat_var,
            &vec![false; web.len()],
        );
    }
    // A scene from a file's bytes, with a mirror and a glass sphere (the transmission and
    // specular kernels): bpt's image mean within 4σ of lavapipe's (its caustics' heavy tails
    // make 64-sample per-pixel variances too rough for the per-pixel test).
    let path = "assets/scenes/cornell-specular.gltf";
    let report = browser_render("bpt", spp, 1, Some(path));
    let errors = report["errors"].as_array().cloned().unwrap_or_default();
    assert!(
        errors.is_empty(),
        "{path}: the page reported errors: {errors:?}"
    );
    let scene = veach::Scene::from_gltf(repo_root().join(path)).unwrap();
    let native = native_render(
        &Renderer::new(veach_tests::gpu(), &scene).unwrap(),
        Method::Bpt,
        spp,
    );
    let (web, web_var) = (triples(&report["mean"]), triples(&report["variance"]));
    veach_tests::z_test_with(
        "browser-bpt-cornell-specular",
        &web,
        &web_var,
        &f64s(&native.film.mean),
        &f64s(&native.film.variance),
        &vec![false; web.len()],
        false,
    );
}

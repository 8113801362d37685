// Per-pass parameters (bind group 1, binding 0) and the pinhole camera.
// Mirrors GpuFrame in crates/veach/src/gpu/layout.rs.

struct Frame {
    world_from_camera: mat4x4<f32>,
    camera_from_world: mat4x4<f32>,
    width: u32,
    height: u32,
    pixel_offset: u32,
    path_count: u32,
    pass_index: u32,
    seed: u32,
    max_depth: u32,
    light_count: u32,
    tan_half_fov: f32,
    aspect: f32,
    // Light subpaths per sample pass over the whole image (= pixels; vpl: the VPL set's light
    // subpaths).
    light_paths: u32,
    // TECHNIQUE_* flags (bpt.wgsl).
    techniques: u32,
    // Virtual point lights: the largest connection term (max rgb of f · G · f) kept
    // (F32_MAX: no clamping).
    vpl_clamp: f32,
    // Per-technique images up to this path length (0: none; bpt.wgsl).
    technique_depth: u32,
    // Where light subpaths store their vertices (LIGHT_STORE_*; bpt.wgsl).
    light_store: u32,
    // 1 if the film has AOVs (path.wgsl: the film; accumulate.wgsl: aov_add), else 0.
    aovs: u32,
    // 1 if the method splats: camera samples wait in film_pass for the pass's splats
    // (accumulate.wgsl, fold_splats.wgsl), else 0.
    fold: u32,
    // Vertex merging (grid.wgsl, merge.wgsl): the pass's merge radius (scene units), and the
    // hash grid's bucket count (a power of two ≥ 256; 0 without merging).
    merge_radius: f32,
    grid_cells: u32,
    // Which half of the queue binding is the current extension queue (path.wgsl): the host
    // copies the bounce's parity here before each bounce (b mod 2), and 1 after (generation
    // appends to half 0, which bounce 0 reads).
    queue_parity: u32,
}

@group(1) @binding(0) var<uniform> frame: Frame;

// The film's options as pipeline constants of the kernels that write them (integrators/plan.rs:
// Kernel::writes_aovs, Kernel::writes_technique_images): false where the film has no AOVs (no
// per-technique images), which compiles their code out; true leaves it to frame.aovs
// (frame.technique_depth). A CPU adapter runs both sides of a branch, so code that a test of
// the frame skips at run time still costs its time there.
override AOVS: bool = true;
override TECHNIQUE_IMAGES: bool = true;

// Whether this render records per-technique images (compiled out without TECHNIQUE_IMAGES).
fn technique_images_on() -> bool {
    return TECHNIQUE_IMAGES && frame.technique_depth != 0u;
}

// The primary ray through image point (x, y) in pixels (y down), box filter over the pixel:
// the camera looks down its local −Z with +Y up (glTF).
fn camera_ray_direction(film: vec2<f32>) -> vec3<f32> {
    let ndc = vec2<f32>(2.0 * film.x / f32(frame.width) - 1.0, 1.0 - 2.0 * film.y / f32(frame.height));
    let dir_cam = vec3<f32>(ndc.x * frame.tan_half_fov * frame.aspect, ndc.y * frame.tan_half_fov, -1.0);
    return normalize((frame.world_from_camera * vec4<f32>(dir_cam, 0.0)).xyz);
}

fn camera_position() -> vec3<f32> {
    return frame.world_from_camera[3].xyz;
}

fn camera_forward() -> vec3<f32> {
    return normalize(-frame.world_from_camera[2].xyz);
}

// Distance from the pinhole to the image plane, in pixels (SmallVCM's convention: the image
// plane is placed so that a pixel has unit area).
fn image_plane_distance() -> f32 {
    return f32(frame.height) / (2.0 * frame.tan_half_fov);
}

// The raster position (x, y in pixels, y down) of world point p, and whether it is in front
// of the camera and inside the image.
fn camera_raster(p: vec3<f32>) -> vec3<f32> {
    let c = (frame.camera_from_world * vec4<f32>(p, 1.0)).xyz;
    if c.z >= 0.0 {
        return vec3<f32>(0.0, 0.0, 0.0);
    }
    let ndc = vec2<f32>(c.x / (-c.z * frame.tan_half_fov * frame.aspect), c.y / (-c.z * frame.tan_half_fov));
    let x = (ndc.x + 1.0) * 0.5 * f32(frame.width);
    let y = (1.0 - ndc.y) * 0.5 * f32(frame.height);
    let inside = x >= 0.0 && y >= 0.0 && x < f32(frame.width) && y < f32(frame.height);
    return vec3<f32>(x, y, select(0.0, 1.0, inside));
}

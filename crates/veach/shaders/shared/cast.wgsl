// Parameters of a one-invocation-per-item dispatch over a 2D grid of workgroups (the grid is
// 2D because a dimension holds at most max_compute_workgroups_per_dimension workgroups).
struct CastParams {
    count: u32,
    row_pitch: u32,
    stride: u32,
    pad1: u32,
}

// The flag a batch cast writes one slot past its rays' outputs when the driver's loop limit
// cut it short (raycast::CUT_SHORT).
const CUT_SHORT: u32 = 0xfffffffeu;

fn dispatch_index(gid: vec3<u32>, row_pitch: u32) -> u32 {
    return gid.y * row_pitch + gid.x;
}

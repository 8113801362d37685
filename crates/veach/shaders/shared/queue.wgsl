// Indirect dispatch arguments (bind group 2), written by the queue setup kernels only:
// at ARGS_EXTEND extend / shade, at ARGS_SHADOW shadow (words; the generated `constants`).
#import path

@group(2) @binding(0) var<storage, read_write> dispatch_args: array<u32, 8>;

// Writes indirect dispatch arguments at `at` for `count` invocations of WORKGROUP, 2D when needed
// (a dimension holds at most 65535 workgroups).
fn write_dispatch(at: u32, count: u32) {
    let groups = (count + WORKGROUP - 1u) / WORKGROUP;
    let x = min(groups, 65535u);
    dispatch_args[at] = x;
    dispatch_args[at + 1u] = select(1u, (groups + x - 1u) / max(x, 1u), x > 0u);
    dispatch_args[at + 2u] = 1u;
}

// Advances vpl_gather to its next chunk of virtual point lights.
// Dispatch: a single invocation, after each vpl_gather dispatch.
// Reads/writes: counters[COUNT_GATHER].
#import path

@compute @workgroup_size(1)
fn main() {
    atomicAdd(&counters[COUNT_GATHER], VPL_CHUNK);
}

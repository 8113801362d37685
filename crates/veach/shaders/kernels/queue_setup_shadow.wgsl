// Writes the indirect arguments of the shadow stage from the shadow queue's length.
// Dispatch: a single invocation.
// Reads/writes: counters, dispatch_args.
#import queue

@compute @workgroup_size(1)
fn main() {
    let n = atomicLoad(&counters[COUNT_SHADOW]);
    atomicAdd(&counters[COUNT_SHADOW_RAYS], n);
    write_dispatch(ARGS_SHADOW, n);
}

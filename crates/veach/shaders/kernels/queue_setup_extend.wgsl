// Starts a bounce: the queue appended to by the previous stage becomes the current one
// (its half of `queues` by frame.queue_parity, which the host flips: path.wgsl), the next and shadow
// queues are emptied, and the indirect arguments of extend/shade are written.
// Dispatch: a single invocation.
// Reads/writes: counters, dispatch_args.
#import queue

@compute @workgroup_size(1)
fn main() {
    let n = atomicLoad(&counters[COUNT_NEXT]);
    atomicStore(&counters[COUNT_CUR], n);
    atomicStore(&counters[COUNT_NEXT], 0u);
    atomicStore(&counters[COUNT_SHADOW], 0u);
    atomicAdd(&counters[COUNT_EXT_RAYS], n);
    write_dispatch(ARGS_EXTEND, n);
}

// all_lanes for adapters with subgroup operations (wgpu::Features::SUBGROUP): true when `b`
// holds in every active invocation of the subgroup, so that a loop that breaks on it exits
// with all its lanes at once. Loops that step a finished lane on in place instead of letting
// it leave use it (intersect.wgsl): on lavapipe every store of a loop body costs a branch
// and a read-modify-write per lane that has left the loop. Variant of module `converge`.
fn all_lanes(b: bool) -> bool {
    return subgroupAll(b);
}

// first_lane for adapters with subgroup operations: the value of the subgroup's first active
// invocation, so that a load at an index drawn from it is one address for all the lanes (on
// lavapipe one cache line where a per-lane loop would miss once per lane; on a GPU one
// broadcast). Its callers must be correct with either variant.
fn first_lane(x: u32) -> u32 {
    return subgroupBroadcastFirst(x);
}

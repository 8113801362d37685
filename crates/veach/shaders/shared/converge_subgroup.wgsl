// all_lanes for adapters with subgroup operations (wgpu::Features::SUBGROUP): true when `b`
// holds in every active invocation of the subgroup, so that a loop that breaks on it exits
// with all its lanes at once. Loops that step a finished lane on in place instead of letting
// it leave use it (intersect.wgsl): on lavapipe every store of a loop body costs a branch
// and a read-modify-write per lane that has left the loop. Variant of module `converge`.
fn all_lanes(b: bool) -> bool {
    return subgroupAll(b);
}

// all_lanes without subgroup operations: each invocation decides for itself, so a loop that
// breaks on it lets each lane leave on its own (converge_subgroup.wgsl is the variant for
// adapters with subgroups). all_lanes gives the same results either way, first_lane results
// distributed the same.
fn all_lanes(b: bool) -> bool {
    return b;
}

// first_lane without subgroup operations: each invocation keeps its own value (the variant
// shares the first active invocation's).
fn first_lane(x: u32) -> u32 {
    return x;
}

// all_lanes without subgroup operations: each invocation decides for itself, so a loop that
// breaks on it lets each lane leave on its own (converge_subgroup.wgsl is the variant for
// adapters with subgroups). The results are the same either way.
fn all_lanes(b: bool) -> bool {
    return b;
}

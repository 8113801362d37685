// Adds the invocation's traversals cut short by the driver's loop limit
// (`traversals_cut_short`, intersect.wgsl) to counters[COUNT_CUT_SHORT], which the host
// checks after a render (wavefront.rs: Error::LoopLimit). Every renderer kernel that traces
// rays calls it once, at its end.
#import path
#import intersect

fn report_cut_short() {
    if traversals_cut_short > 0u {
        atomicAdd(&counters[COUNT_CUT_SHORT], traversals_cut_short);
    }
}

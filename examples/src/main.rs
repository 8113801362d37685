//! Placeholder until the embedding examples land.
fn main() {}

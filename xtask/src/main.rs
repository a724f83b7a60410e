//! Project tasks: `cargo xtask bench`.
fn main() {}

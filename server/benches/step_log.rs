//! Step-log writes per second (filled in by the store work).
fn main() {}

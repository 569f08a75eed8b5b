//! The `doie` command-line tool.
fn main() {}

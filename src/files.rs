//! File output of the commands: the run driver's atomic writes and user-file reads, and one
//! JSON object on stdout.

pub use gem_driver::files::{read_text, write_atomic};

/// Prints one JSON object on stdout.
pub fn print_json(value: &serde_json::Value) {
    println!("{value}");
}

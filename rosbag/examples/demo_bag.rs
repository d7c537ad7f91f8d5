//! Writes the demo bags that tests/python/bag_check.py opens with readers written elsewhere
//! (Python `mcap` + `mcap-ros2-support`, and `rosbags`):
//!
//! - `<out>/demo_plain`: 12 iterations in one file;
//! - `<out>/demo_split`: 40 iterations split into several files;
//! - `<out>/demo_recovered`: 15 iterations flushed, then the writer abandoned as a SIGKILL
//!   would (no finish, no destructor), then `recover`.
//!
//! and `<out>/manifest.json` with the iterations each bag holds.
//!
//! `cargo run -p sprl-rosbag --example demo_bag -- <out>`

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .ok_or("usage: demo_bag <output directory>")?;
    let out = Path::new(&out);
    if out.exists() {
        return Err(format!("{} exists; give a new directory", out.display()).into());
    }
    print!("{}", common::write_demo_bags(out)?);
    Ok(())
}

//! `map::ply::read_ply_from_bytes` on arbitrary bytes.
//! Registered commented out in Cargo.toml until the PLY reader is merged.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use xgs_core::map::ply::read_ply_from_bytes;

fuzz_target!(|data: &[u8]| {
    let _ = read_ply_from_bytes(data, Path::new("fuzz.ply"));
});

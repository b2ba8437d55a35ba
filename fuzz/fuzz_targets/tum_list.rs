//! `tum::parse_list` (rgb.txt / depth.txt lists) on arbitrary UTF-8 text.
//! Registered commented out in Cargo.toml until the TUM reader is merged.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use xgs_core::io::tum::parse_list;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = parse_list(text, Path::new("fuzz.txt"));
    }
});

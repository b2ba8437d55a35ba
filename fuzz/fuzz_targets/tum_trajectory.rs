//! `Trajectory::parse_tum` on arbitrary UTF-8 text.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use xgs_core::io::trajectory::Trajectory;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = Trajectory::parse_tum(text, Path::new("fuzz.txt"));
    }
});

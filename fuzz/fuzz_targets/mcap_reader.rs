//! `McapSequence::from_bytes` on arbitrary bytes, then the first frames: corrupt containers
//! and messages must be typed errors, never panics.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use xgs_core::io::mcap::{McapOptions, McapSequence};

fuzz_target!(|data: &[u8]| {
    let opts = McapOptions::default();
    if let Ok(seq) = McapSequence::from_bytes(data.to_vec(), Path::new("fuzz.mcap"), &opts) {
        for frame in seq.take(4) {
            if frame.is_err() {
                break;
            }
        }
    }
});

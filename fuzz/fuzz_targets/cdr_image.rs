//! Every CDR decoder of xgs-core on the same arbitrary bytes, and the pixel conversions on
//! whatever decodes: none may panic, hang or allocate far beyond the input.
#![no_main]

use libfuzzer_sys::fuzz_target;
use xgs_core::io::cdr;
use xgs_core::io::mcap::pixels;

fuzz_target!(|data: &[u8]| {
    let _ = cdr::decode_header(data);
    if let Ok(img) = cdr::decode_image(data) {
        let _ = pixels::raw_to_rgb(&img);
        let _ = pixels::raw_to_depth(&img);
        let _ = pixels::raw_role(&img.encoding);
    }
    if let Ok(img) = cdr::decode_compressed_image(data) {
        let _ = pixels::compressed_role(&img.format, img.data);
        let _ = pixels::compressed_to_rgb(&img);
        let _ = pixels::compressed_to_depth(&img);
    }
    let _ = cdr::decode_camera_info(data);
    let _ = cdr::decode_pose_stamped(data);
    let _ = cdr::decode_tf_message(data);
});

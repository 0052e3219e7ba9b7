//! NRRD header parser over arbitrary bytes: must return a header or an error
//! message, never panic, and a header it accepts must describe a volume whose
//! size fits in 64 bits.
#![no_main]

use crease::volume::bytes::volume_bytes;
use crease::volume::nrrd::parse_nrrd_header;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(h) = parse_nrrd_header(data) {
        assert!(h.header_len <= data.len());
        assert!(volume_bytes(h.dims, h.components, h.dtype.size()).is_ok());
    }
});

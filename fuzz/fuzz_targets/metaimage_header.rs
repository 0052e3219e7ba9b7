//! MetaImage header parser over arbitrary bytes: a header or an error message,
//! never a panic.
#![no_main]

use crease::volume::metaimage::parse_meta_header;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(h) = parse_meta_header(data) {
        assert!(h.header_len <= data.len());
    }
});

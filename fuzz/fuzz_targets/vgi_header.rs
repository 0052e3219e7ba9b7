//! VGStudio `.vgi` header parser over arbitrary bytes: a header or an error
//! message, never a panic; an accepted header describes a volume whose size
//! fits in 64 bits and has positive finite spacing.
#![no_main]

use crease::volume::bytes::volume_bytes;
use crease::volume::vgi::parse_vgi;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(h) = parse_vgi(data) {
        assert!(volume_bytes(h.dims, 1, h.dtype.size()).is_ok());
        if let Some(s) = h.spacing {
            assert!(s.iter().all(|v| v.is_finite() && *v > 0.0), "{s:?}");
        }
    }
});

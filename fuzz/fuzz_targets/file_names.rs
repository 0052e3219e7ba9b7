//! Slice-file name handling of TIFF stacks and MetaImage lists: glob matching
//! never panics, and natural order is a total order (antisymmetric, consistent
//! with equality of the strings' digit-free parts).
#![no_main]

use crease::volume::files::{glob_match, natural_cmp};
use libfuzzer_sys::fuzz_target;
use std::cmp::Ordering;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let mut parts = text.splitn(3, '\n');
    let (a, b, c) = (
        parts.next().unwrap_or(""),
        parts.next().unwrap_or(""),
        parts.next().unwrap_or(""),
    );
    let _ = glob_match(a, b);
    let _ = glob_match(b, a);
    assert_eq!(natural_cmp(a, b), natural_cmp(b, a).reverse(), "{a:?} {b:?}");
    assert_eq!(natural_cmp(a, a), Ordering::Equal);
    // Transitivity on the three strings.
    let (ab, bc, ac) = (natural_cmp(a, b), natural_cmp(b, c), natural_cmp(a, c));
    if ab != Ordering::Greater && bc != Ordering::Greater {
        assert_ne!(ac, Ordering::Greater, "{a:?} {b:?} {c:?}");
    }
});

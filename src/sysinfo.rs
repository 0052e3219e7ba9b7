//! What the operating system says about this process.

/// Peak resident set size of this process so far, in bytes (`getrusage`).
pub fn peak_rss_bytes() -> u64 {
    // SAFETY: a zeroed rusage is valid for getrusage to fill in.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: RUSAGE_SELF with a valid pointer.
    let r = unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    if r == 0 {
        u.ru_maxrss as u64 * 1024
    } else {
        0
    }
}

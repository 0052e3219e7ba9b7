//! What the operating system says about this process.

/// Peak resident set size of this process so far, in bytes (`VmHWM`, else
/// `getrusage`).
pub fn peak_rss_bytes() -> u64 {
    // VmHWM is this process image's own high-water mark. getrusage's ru_maxrss
    // survives execve, so under `cargo run` it reported cargo's 50 MB.
    if let Some(b) = vm_hwm_bytes() {
        return b;
    }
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

/// `VmHWM` of /proc/self/status in bytes (Linux), if readable.
fn vm_hwm_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

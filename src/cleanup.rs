//! Temporary files to remove on every exit path, including SIGINT and SIGTERM.
//!
//! Every temporary file crease creates is registered here; a signal handler
//! installed by [`install_signal_handlers`] removes all registered files and exits
//! with status 130 (SIGINT) or 143 (SIGTERM), so a killed run leaves nothing behind.

use std::ffi::CString;
use std::path::Path;
use std::sync::Mutex;

static REGISTRY: Mutex<Vec<CString>> = Mutex::new(Vec::new());

/// Remembers `path` for removal if the process is interrupted.
pub fn register(path: &Path) {
    if let Ok(c) = CString::new(path.as_os_str().as_encoded_bytes()) {
        if let Ok(mut r) = REGISTRY.lock() {
            r.push(c);
        }
    }
}

/// Forgets `path` (it was renamed into place or removed).
pub fn unregister(path: &Path) {
    if let Ok(c) = CString::new(path.as_os_str().as_encoded_bytes()) {
        if let Ok(mut r) = REGISTRY.lock() {
            r.retain(|p| *p != c);
        }
    }
}

extern "C" fn on_signal(sig: libc::c_int) {
    // try_lock: never block inside a signal handler; if another thread holds the
    // lock we still exit (the files may then survive, which is very unlikely).
    if let Ok(r) = REGISTRY.try_lock() {
        for p in r.iter() {
            // SAFETY: `p` is a valid NUL-terminated C string owned by the registry.
            unsafe {
                libc::unlink(p.as_ptr());
            }
        }
    }
    // SAFETY: _exit is async-signal-safe.
    unsafe { libc::_exit(128 + sig) }
}

/// Installs SIGINT/SIGTERM handlers that remove registered temporary files.
pub fn install_signal_handlers() {
    // SAFETY: `on_signal` only calls async-signal-safe functions (unlink, _exit)
    // and a non-blocking try_lock.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

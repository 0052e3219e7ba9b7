//! Temporary files to remove on every exit path, including signals.
//!
//! Every temporary file crease creates is registered here. The handlers that
//! [`install_signal_handlers`] installs remove all registered files, say on
//! stderr what happened, and exit:
//!
//! | signal | cause | exit |
//! | --- | --- | --- |
//! | SIGINT, SIGTERM, SIGHUP | interrupted or killed job | 128 + signal (130, 143, 129) |
//! | SIGBUS | a memory-mapped input shrank (or its disk failed) while being read | 2 |
//! | SIGPIPE | the reader of stdout went away (`crease info … \| head`) | 141, silently |
//!
//! SIGXFSZ (a write past the file-size limit, `ulimit -f`) is ignored instead,
//! so the write fails with `EFBIG` and is reported like a full disk, through the
//! ordinary error path that removes the temporary files.
//!
//! [`OomExit`], the binary's global allocator, does the same for an allocation
//! the system refuses (slices too large for the machine): a message, the
//! temporary files removed, exit 1 — instead of an abort with a backtrace.

use std::alloc::{GlobalAlloc, Layout, System};
use std::ffi::CString;
use std::path::Path;
use std::sync::Mutex;

static REGISTRY: Mutex<Vec<CString>> = Mutex::new(Vec::new());

/// The memory-mapped input file being read, named by the SIGBUS message.
static MAPPED: Mutex<Option<CString>> = Mutex::new(None);

/// Remembers `path` for removal if the process is interrupted.
pub(crate) fn register(path: &Path) {
    if let Ok(c) = CString::new(path.as_os_str().as_encoded_bytes()) {
        if let Ok(mut r) = REGISTRY.lock() {
            r.push(c);
        }
    }
}

/// Forgets `path` (it was renamed into place or removed).
pub(crate) fn unregister(path: &Path) {
    if let Ok(c) = CString::new(path.as_os_str().as_encoded_bytes()) {
        if let Ok(mut r) = REGISTRY.lock() {
            r.retain(|p| *p != c);
        }
    }
}

/// Records the memory-mapped input file (`None` when nothing is mapped), so
/// that a SIGBUS raised by touching its pages names it.
pub(crate) fn set_mapped_input(path: Option<&Path>) {
    let c = path.and_then(|p| CString::new(p.as_os_str().as_encoded_bytes()).ok());
    if let Ok(mut m) = MAPPED.lock() {
        *m = c;
    }
}

/// Writes `bytes` to stderr from a signal handler (async-signal-safe).
fn write_stderr(bytes: &[u8]) {
    // SAFETY: write(2) is async-signal-safe; the buffer is valid for its length.
    unsafe {
        libc::write(2, bytes.as_ptr().cast(), bytes.len());
    }
}

/// Removes every registered temporary file (from a signal handler).
fn remove_registered() {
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
}

extern "C" fn on_signal(sig: libc::c_int) {
    remove_registered();
    let msg: &[u8] = match sig {
        libc::SIGINT => {
            b"crease: interrupted (SIGINT): stopped, no output written, temporary files removed\n"
        }
        libc::SIGTERM => {
            b"crease: terminated (SIGTERM): stopped, no output written, temporary files removed\n"
        }
        _ => b"crease: hangup (SIGHUP): stopped, no output written, temporary files removed\n",
    };
    write_stderr(msg);
    // SAFETY: _exit is async-signal-safe.
    unsafe { libc::_exit(128 + sig) }
}

extern "C" fn on_sigbus(_sig: libc::c_int) {
    remove_registered();
    write_stderr(b"crease: error: ");
    if let Ok(m) = MAPPED.try_lock() {
        if let Some(p) = m.as_ref() {
            write_stderr(p.as_bytes());
            write_stderr(b": ");
        }
    }
    write_stderr(
        b"the memory-mapped input shrank while being read, or its disk failed (SIGBUS): \
          stopped, no output written, temporary files removed\n",
    );
    // SAFETY: _exit is async-signal-safe.
    unsafe { libc::_exit(2) }
}

extern "C" fn on_sigpipe(sig: libc::c_int) {
    // The reader of our output is gone: like any Unix filter, stop quietly
    // (Rust's default, an ignored SIGPIPE, made `println!` panic instead).
    remove_registered();
    // SAFETY: _exit is async-signal-safe.
    unsafe { libc::_exit(128 + sig) }
}

/// Installs the handlers of the table above: SIGINT/SIGTERM/SIGHUP and SIGBUS
/// remove registered temporary files and exit; SIGXFSZ is ignored.
pub fn install_signal_handlers() {
    // SAFETY: the handlers only call async-signal-safe functions (unlink,
    // write, _exit) and non-blocking try_locks; SIG_IGN is always valid.
    unsafe {
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            let old = libc::signal(sig, on_signal as *const () as libc::sighandler_t);
            // A signal the parent ignores stays ignored (`nohup`, `cmd &` in a
            // script): only SIGTERM is always handled.
            if old == libc::SIG_IGN && sig != libc::SIGTERM {
                libc::signal(sig, libc::SIG_IGN);
            }
        }
        libc::signal(libc::SIGBUS, on_sigbus as *const () as libc::sighandler_t);
        libc::signal(libc::SIGPIPE, on_sigpipe as *const () as libc::sighandler_t);
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
}

/// The system allocator, except that a refused allocation ends the process
/// cleanly: "crease: error: out of memory ...", temporary files removed, exit 1.
///
/// Installed by the binary (`#[global_allocator]`); the library does not
/// impose it. It turns `try_reserve` failures into that exit too, which for a
/// command-line run is the same outcome as the error they would return.
pub struct OomExit;

/// Writes `n` in decimal to stderr without allocating.
fn write_decimal(mut n: usize) {
    let mut buf = [0u8; 20];
    let mut i = buf.len();
    loop {
        i -= 1;
        buf[i] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    write_stderr(&buf[i..]);
}

/// Reports a refused allocation of `size` bytes, removes temporary files, exits 1.
fn out_of_memory(size: usize) -> ! {
    remove_registered();
    write_stderr(b"crease: error: out of memory: an allocation of ");
    write_decimal(size);
    write_stderr(
        b" bytes was refused (are the volume's slices too large for this machine?): \
          stopped, no output written, temporary files removed\n",
    );
    // SAFETY: _exit is always safe to call; it does not return.
    unsafe { libc::_exit(1) }
}

// SAFETY: every call is forwarded to `System` with the same arguments; a null
// result never returns to the caller (the process exits).
unsafe impl GlobalAlloc for OomExit {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded unchanged; the caller upholds `alloc`'s contract.
        let p = unsafe { System.alloc(layout) };
        if p.is_null() {
            out_of_memory(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as for `alloc`.
        let p = unsafe { System.alloc_zeroed(layout) };
        if p.is_null() {
            out_of_memory(layout.size());
        }
        p
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as for `alloc`; `ptr` came from this allocator (= System).
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if p.is_null() {
            out_of_memory(new_size);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from this allocator (= System) with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

//! Fault injection through the binary: a temporary directory or output that
//! runs out of space, SIGINT/SIGTERM/SIGHUP in the middle of a run, an input
//! file that shrinks while it is memory-mapped, output directories that are
//! missing or unwritable and output paths that are directories. Each must end
//! with a non-zero exit, a clear message, no output file and no temporary file
//! (`--temp-dir` points at a fresh directory that is checked empty afterwards).
//!
//! Out of space needs no root: the child runs with RLIMIT_FSIZE (writes past it
//! fail with EFBIG once crease ignores SIGXFSZ, which it must do itself). Where
//! the test runs as root and `mount` works, a small tmpfs gives a real ENOSPC;
//! elsewhere that part skips with a message.

mod common;

use common::{assert_clean_failure, crease};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A fresh work area: `in/` for inputs, `tmp/` for `--temp-dir`, `out/` for outputs.
struct Area {
    _dir: tempfile::TempDir,
    input: PathBuf,
    tmp: PathBuf,
    out: PathBuf,
}

impl Area {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let [input, tmp, out] = ["in", "tmp", "out"].map(|n| dir.path().join(n));
        for d in [&input, &tmp, &out] {
            std::fs::create_dir(d).unwrap();
        }
        Area {
            _dir: dir,
            input,
            tmp,
            out,
        }
    }

    /// Asserts that neither `tmp/` nor `out/` holds anything.
    fn assert_clean(&self, what: &str) {
        for d in [&self.tmp, &self.out] {
            let left: Vec<_> = std::fs::read_dir(d)
                .unwrap()
                .map(|e| e.unwrap().file_name())
                .collect();
            assert!(
                left.is_empty(),
                "{what}: left behind in {}: {left:?}",
                d.display()
            );
        }
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Writes a noisy rotated block volume `name` into `dir` with `crease synth`.
fn synth(dir: &Path, name: &str, dims: &str) -> PathBuf {
    let p = dir.join(name);
    let out = crease()
        .args(["synth", "block", "--dims", dims, "--rotate", "30,20,10"])
        .args(["--noise", "300", "-o", s(&p)])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    p
}

/// `crease extract VOL --iso 15500 -o OUT --temp-dir TMP --quiet` plus `extra`.
fn extract_cmd(vol: &str, out: &Path, tmp: &Path, extra: &[&str]) -> Command {
    let mut c = crease();
    c.args([
        "extract",
        vol,
        "--iso",
        "15500",
        "-o",
        s(out),
        "--temp-dir",
        s(tmp),
    ])
    .args(["--quiet"])
    .args(extra)
    .stdin(Stdio::null());
    c
}

/// Runs `cmd` with its file-size limit (RLIMIT_FSIZE) at `bytes`. SIGXFSZ is
/// left at its default (kill): crease has to ignore it itself.
fn with_fsize_limit(mut cmd: Command, bytes: u64) -> Output {
    // SAFETY: only setrlimit, which is async-signal-safe, between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            let lim = libc::rlimit {
                rlim_cur: bytes as libc::rlim_t,
                rlim_max: bytes as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.output().unwrap()
}

/// Chunk-store and mesh sizes of a normal run of `vol`.
fn reference_sizes(area: &Area, vol: &str) -> (u64, u64) {
    let mesh = area.out.join("ref.ply");
    let report = area.input.join("ref.json");
    let out = extract_cmd(vol, &mesh, &area.tmp, &["--report", s(&report)])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let sizes = (
        r["chunk_store_bytes"].as_u64().unwrap(),
        std::fs::metadata(&mesh).unwrap().len(),
    );
    std::fs::remove_file(&mesh).unwrap();
    sizes
}

#[test]
fn file_size_limit_on_the_chunk_store_and_on_the_output() {
    let area = Area::new();
    let vol = synth(&area.input, "v.nhdr", "64,64,48");
    let (chunks, mesh) = reference_sizes(&area, s(&vol));
    assert!(
        chunks * 11 / 10 < mesh,
        "chunk store {chunks} B vs mesh {mesh} B"
    );
    area.assert_clean("reference run");
    let out_mesh = area.out.join("v.ply");

    // The temporary chunk store cannot grow past half its size.
    let cmd = extract_cmd(s(&vol), &out_mesh, &area.tmp, &[]);
    let out = with_fsize_limit(cmd, chunks / 2);
    assert_clean_failure(&out, 1, &["chunks", "File too large"]);
    area.assert_clean("chunk store over RLIMIT_FSIZE");

    // The chunk store fits, the mesh does not.
    let cmd = extract_cmd(s(&vol), &out_mesh, &area.tmp, &[]);
    let out = with_fsize_limit(cmd, (chunks + mesh) / 2);
    assert_clean_failure(&out, 1, &["v.ply", "File too large"]);
    area.assert_clean("mesh over RLIMIT_FSIZE");

    // synth's volume writer too: nothing half-written.
    let mut cmd = crease();
    cmd.args(["synth", "box", "--dims", "64,64,64", "-o"])
        .arg(area.out.join("s.nhdr"));
    let out = with_fsize_limit(cmd, 100_000);
    assert_clean_failure(&out, 1, &["File too large"]);
    area.assert_clean("synth over RLIMIT_FSIZE");
}

/// A tmpfs of `kib` KiB mounted on `dir` for the life of the value.
struct Tmpfs(PathBuf);

impl Tmpfs {
    /// Mounts it, or says why not (not root, no `mount`, not permitted).
    fn mount(dir: &Path, kib: u64, read_only: bool) -> Result<Tmpfs, String> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            return Err("not running as root".into());
        }
        let opts = format!("size={kib}k{}", if read_only { ",ro" } else { "" });
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &opts, "tmpfs"])
            .arg(dir)
            .output()
            .map_err(|e| format!("mount: {e}"))?;
        if !out.status.success() {
            return Err(format!(
                "mount failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ));
        }
        Ok(Tmpfs(dir.to_path_buf()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn full_disk_for_the_chunk_store_and_for_the_output() {
    let area = Area::new();
    let vol = synth(&area.input, "v.nhdr", "64,64,48");
    let (chunks, mesh) = reference_sizes(&area, s(&vol));
    let out_mesh = area.out.join("v.ply");
    let tmpfs = match Tmpfs::mount(&area.tmp, (chunks / 2 / 1024).max(4), false) {
        Ok(m) => m,
        Err(why) => {
            eprintln!("SKIP full_disk_for_the_chunk_store_and_for_the_output: {why}");
            return;
        }
    };
    let out = extract_cmd(s(&vol), &out_mesh, &area.tmp, &[])
        .output()
        .unwrap();
    assert_clean_failure(&out, 1, &["chunks", "No space left on device"]);
    area.assert_clean("chunk store on a full tmpfs");
    drop(tmpfs);

    let _full = Tmpfs::mount(&area.out, ((chunks + mesh) / 2 / 1024).max(4), false).unwrap();
    let out = extract_cmd(s(&vol), &out_mesh, &area.tmp, &[])
        .output()
        .unwrap();
    assert_clean_failure(&out, 1, &["v.ply", "No space left on device"]);
    area.assert_clean("mesh on a full tmpfs");
}

/// Polls until `dir` holds a file (the run has started its chunk store).
fn wait_for_file(dir: &Path, child: &mut Child) {
    let start = Instant::now();
    while std::fs::read_dir(dir).unwrap().next().is_none() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before starting"
        );
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no chunk store appeared"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Sends `sig` to `child` mid-run and returns its exit code (128 + signal if
/// it died of one) and stderr.
fn interrupt(child: Child, sig: libc::c_int) -> (i32, String) {
    use std::os::unix::process::ExitStatusExt;
    // SAFETY: kill with the pid of our own, not yet reaped child.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, sig) }, 0);
    let out = child.wait_with_output().unwrap();
    let code = out
        .status
        .code()
        .unwrap_or_else(|| 128 + out.status.signal().unwrap_or(0));
    (code, String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn sigint_sigterm_and_sighup_mid_run_leave_nothing_behind() {
    // The input reaches the run from a writer thread that stops at three
    // quarters of the volume until the signal has been sent: the run cannot
    // finish first however fast the machine is, and the test never blocks on
    // the pipe (the handler exits without reading further).
    let area = Area::new();
    let (_, raw) = big_mapped_volume(&area);
    let bytes = std::fs::read(&raw).unwrap();
    for (sig, code, name) in [
        (libc::SIGINT, 130, "SIGINT"),
        (libc::SIGTERM, 143, "SIGTERM"),
        (libc::SIGHUP, 129, "SIGHUP"),
    ] {
        let run = Area::new();
        let mut child = crease();
        child
            .args(["extract", "-", "--dims", "256,256,256", "--dtype", "u16"])
            .args(["--iso", "15500"])
            .args(["-o", s(&run.out.join("m.ply")), "--temp-dir", s(&run.tmp)])
            .args(["--report", s(&run.out.join("r.json")), "--quiet"])
            .stdin(Stdio::piped())
            .stderr(Stdio::piped());
        // A test run started in the background (`cargo test &`, nohup) hands
        // its children SIGINT (and under nohup SIGHUP) ignored, and crease
        // keeps an inherited SIG_IGN as a background job expects: give the
        // child the default dispositions so the handler under test is the one
        // installed.
        // SAFETY: only async-signal-safe calls between fork and exec.
        unsafe {
            child.pre_exec(|| {
                libc::signal(libc::SIGINT, libc::SIG_DFL);
                libc::signal(libc::SIGHUP, libc::SIG_DFL);
                Ok(())
            });
        }
        let mut child = child.spawn().unwrap();
        let (resume, stalled) = std::sync::mpsc::channel::<()>();
        let mut stdin = child.stdin.take().unwrap();
        let input = bytes.clone();
        let writer = std::thread::spawn(move || {
            use std::io::Write;
            let stall_at = input.len() / 4 * 3;
            if stdin.write_all(&input[..stall_at]).is_ok() {
                let _ = stalled.recv();
                let _ = stdin.write_all(&input[stall_at..]);
            }
        });
        wait_for_file(&run.tmp, &mut child);
        std::thread::sleep(Duration::from_millis(300));
        assert!(
            child.try_wait().unwrap().is_none(),
            "{name}: the run ended before the signal"
        );
        let (got, stderr) = interrupt(child, sig);
        drop(resume);
        writer.join().unwrap();
        assert_eq!(got, code, "{name}: exit code; stderr: {stderr}");
        assert!(
            stderr.contains(name) && stderr.contains("temporary files removed"),
            "{stderr}"
        );
        run.assert_clean(name);
    }
}

/// Writes a 256³ u16 `.nhdr` + `.raw` (32 MiB, mapped in one window).
fn big_mapped_volume(area: &Area) -> (PathBuf, PathBuf) {
    let vol = synth(&area.input, "big.nhdr", "256,256,256");
    (vol, area.input.join("big.raw"))
}

#[test]
fn input_shrinking_while_mapped_is_a_clear_error() {
    let area = Area::new();
    let (vol, raw) = big_mapped_volume(&area);
    let len = std::fs::metadata(&raw).unwrap().len();
    let mut child = extract_cmd(s(&vol), &area.out.join("m.ply"), &area.tmp, &[])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_file(&area.tmp, &mut child);
    std::fs::OpenOptions::new()
        .write(true)
        .open(&raw)
        .unwrap()
        .set_len(len / 4)
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "not a clean exit 2: {stderr}");
    assert!(
        stderr.contains("big.raw") && stderr.contains("shrank"),
        "{stderr}"
    );
    area.assert_clean("input truncated mid-run");
}

#[test]
fn sigbus_on_a_mapped_input_is_reported_and_cleaned_up() {
    // The race the per-slice size check cannot close (truncation between the
    // check and the access) ends in SIGBUS; its handler is exercised directly.
    let area = Area::new();
    let (vol, _) = big_mapped_volume(&area);
    let mut child = extract_cmd(s(&vol), &area.out.join("m.ply"), &area.tmp, &[])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_file(&area.tmp, &mut child);
    let (code, stderr) = interrupt(child, libc::SIGBUS);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("SIGBUS") && stderr.contains("shrank"),
        "{stderr}"
    );
    area.assert_clean("SIGBUS");
}

#[test]
fn missing_unwritable_and_directory_outputs() {
    let area = Area::new();
    let vol = synth(&area.input, "v.nhdr", "24,24,20");
    let vol = s(&vol);
    let missing = area.out.join("no/such/dir/m.ply");
    let out = extract_cmd(vol, &missing, &area.tmp, &[]).output().unwrap();
    assert_clean_failure(&out, 2, &["m.ply", "does not exist"]);
    area.assert_clean("missing output directory");

    let report = area.out.join("nodir/r.json");
    let mesh = area.out.join("m.ply");
    let out = extract_cmd(vol, &mesh, &area.tmp, &["--report", s(&report)])
        .output()
        .unwrap();
    assert_clean_failure(&out, 2, &["r.json", "does not exist"]);
    area.assert_clean("missing report directory: refused before the mesh is written");

    let dir = area.out.join("d.ply");
    std::fs::create_dir(&dir).unwrap();
    let out = extract_cmd(vol, &dir, &area.tmp, &[]).output().unwrap();
    assert_clean_failure(&out, 2, &["d.ply", "is a directory"]);
    std::fs::remove_dir(&dir).unwrap();
    area.assert_clean("output path is a directory");

    let out = extract_cmd(vol, &mesh, &area.out.join("no-such-tmp"), &[])
        .output()
        .unwrap();
    assert_clean_failure(
        &out,
        2,
        &["no-such-tmp", "temporary directory", "does not exist"],
    );
    area.assert_clean("missing --temp-dir");

    // An unwritable output directory: a read-only mount as root (root ignores
    // permission bits), mode 0500 otherwise.
    let ro = area.out.join("ro");
    std::fs::create_dir(&ro).unwrap();
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    let _mount = if root {
        match Tmpfs::mount(&ro, 64, true) {
            Ok(m) => Some(m),
            Err(why) => {
                eprintln!("SKIP unwritable output directory: {why}");
                return;
            }
        }
    } else {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o500)).unwrap();
        None
    };
    let out = extract_cmd(vol, &ro.join("m.ply"), &area.tmp, &[])
        .output()
        .unwrap();
    let why = if root {
        "Read-only file system"
    } else {
        "Permission denied"
    };
    assert_clean_failure(&out, 1, &["m.ply", why]);
    assert_eq!(std::fs::read_dir(&ro).unwrap().count(), 0);
    let left: Vec<_> = std::fs::read_dir(&area.tmp).unwrap().collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_closed_stdout_pipe_stops_quietly_without_a_panic() {
    // `crease synth … -o - | head -c 10`: the reader goes away mid-stream.
    let mut child = crease()
        .args(["synth", "box", "--dims", "256,256,256", "-o", "-"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = child.stdout.take().unwrap();
    let mut first = [0u8; 10];
    std::io::Read::read_exact(&mut out, &mut first).unwrap();
    drop(out);
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!result.status.success(), "a broken pipe is not a success");
    // `info` printing its text to a pipe closed after one line.
    let dir = tempfile::tempdir().unwrap();
    let vol = dir.path().join("v.nhdr");
    assert!(crease()
        .args(["synth", "box", "--dims", "16,16,16", "-o"])
        .arg(&vol)
        .output()
        .unwrap()
        .status
        .success());
    let mut info = crease()
        .arg("info")
        .arg(&vol)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(info.stdout.take());
    let r = info.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
}

//! `extract --follow` (issue 17, part 5): mesh a reconstruction while it is
//! being written.
//!
//! A writer thread produces the slices of a synth volume slowly, in natural
//! name order (`slice_1.tif` … `slice_24.tif`, unpadded), one of them written
//! in two steps with a pause between (so a reader that trusts a size that
//! stood still once would read half a file), one renamed into place from a
//! `.part` name, with a text file beside them. `extract --follow`, started
//! before the first slice exists, writes the same mesh bytes as `extract` on
//! the finished folder, and is done soon after the last slice. The same for a
//! DICOM series and for a raw file that grows. A folder that stops growing
//! fails after `--follow-timeout` with a clean exit 2 naming the slice, and
//! leaves no mesh; `--follow` without `--iso` is refused up front.

mod common;

use common::dicom_write::{write_img, Img};
use common::{assert_clean_failure, crease, run, run_ok};
use crease::volume::{open, RawLayout};
use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};
use tiff::encoder::{colortype, TiffEncoder};

const N: usize = 24;
const ISO: &str = "15500";

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A rotated block, 32 × 28 × N u16, and its slices.
fn volume(dir: &Path) -> (PathBuf, Vec<Vec<f32>>) {
    let nrrd = dir.join("ref.nrrd");
    let dims = format!("32,28,{N}");
    run_ok(&[
        "synth",
        "block",
        "--dims",
        &dims,
        "--rotate",
        "10,-15,5",
        "--noise",
        "300",
        "-o",
        s(&nrrd),
    ]);
    let mut src = open(s(&nrrd), &RawLayout::default()).unwrap();
    let n = src.info().grid.slice_len();
    let slices = (0..N)
        .map(|_| {
            let mut v = vec![0f32; n];
            src.next_slice(&mut v).unwrap();
            v
        })
        .collect();
    (nrrd, slices)
}

/// One slice as TIFF bytes (uncompressed, u16).
fn tiff_bytes(slice: &[f32]) -> Vec<u8> {
    let data: Vec<u16> = slice.iter().map(|&v| v as u16).collect();
    let mut cur = Cursor::new(Vec::new());
    TiffEncoder::new(&mut cur)
        .unwrap()
        .write_image::<colortype::Gray16>(32, 28, &data)
        .unwrap();
    cur.into_inner()
}

/// `crease extract INPUT --iso ISO -o MESH` + `extra`, to completion.
fn extract(input: &Path, mesh: &Path, extra: &[&str]) {
    let mut args = vec!["extract", s(input), "--iso", ISO, "-o", s(mesh)];
    args.extend_from_slice(extra);
    let out = run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Starts `crease extract INPUT --follow --iso ISO -o MESH` + `extra`.
fn spawn_follow(input: &Path, mesh: &Path, extra: &[&str]) -> Child {
    let mut args = vec![
        "extract",
        s(input),
        "--follow",
        "--iso",
        ISO,
        "-o",
        s(mesh),
        "-q",
    ];
    args.extend_from_slice(extra);
    crease()
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for the follower; returns the time from `last_write` to its exit.
fn finish(child: Child, last_write: Instant) -> Duration {
    let out = child.wait_with_output().unwrap();
    let lag = last_write.elapsed();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    lag
}

/// Writes `files` (name, bytes) into `dir` slowly, in order: file `split`
/// in two steps with a pause, file `renamed` under a `.part` name first.
fn slow_writer(
    dir: PathBuf,
    files: Vec<(String, Vec<u8>)>,
    split: usize,
    renamed: usize,
) -> std::thread::JoinHandle<Instant> {
    std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        std::fs::write(dir.join("notes.txt"), "reconstruction log").unwrap();
        for (k, (name, bytes)) in files.iter().enumerate() {
            let path = dir.join(name);
            if k == split {
                let mut f = std::fs::File::create(&path).unwrap();
                f.write_all(&bytes[..bytes.len() / 2]).unwrap();
                f.flush().unwrap();
                std::thread::sleep(Duration::from_millis(900));
                f.write_all(&bytes[bytes.len() / 2..]).unwrap();
            } else if k == renamed {
                let part = dir.join(format!("{name}.part"));
                std::fs::write(&part, bytes).unwrap();
                std::thread::sleep(Duration::from_millis(50));
                std::fs::rename(&part, &path).unwrap();
            } else {
                std::fs::write(&path, bytes).unwrap();
            }
            std::thread::sleep(Duration::from_millis(40));
        }
        Instant::now()
    })
}

#[test]
fn a_tiff_stack_written_slowly_meshes_like_the_finished_folder() {
    let dir = tempfile::tempdir().unwrap();
    let (_, slices) = volume(dir.path());
    let files: Vec<(String, Vec<u8>)> = slices
        .iter()
        .enumerate()
        .map(|(z, sl)| (format!("slice_{}.tif", z + 1), tiff_bytes(sl)))
        .collect();
    let done = dir.path().join("done");
    std::fs::create_dir(&done).unwrap();
    for (name, bytes) in &files {
        std::fs::write(done.join(name), bytes).unwrap();
    }
    let reference = dir.path().join("ref.ply");
    extract(&done, &reference, &[]);

    // The last file is the one written in two steps: nothing after it tells
    // the reader that it is complete.
    let live = dir.path().join("live");
    std::fs::create_dir(&live).unwrap();
    let mesh = dir.path().join("live.ply");
    let child = spawn_follow(&live, &mesh, &["--slices", &N.to_string()]);
    let writer = slow_writer(live.clone(), files, N - 1, 9);
    let last_write = writer.join().unwrap();
    let lag = finish(child, last_write);
    assert!(
        std::fs::read(&mesh).unwrap() == std::fs::read(&reference).unwrap(),
        "the followed mesh differs from the finished folder's"
    );
    assert!(
        lag < Duration::from_secs(5),
        "the mesh came {lag:?} after the last slice"
    );
}

#[test]
fn a_dicom_series_written_slowly_meshes_like_the_finished_folder() {
    let dir = tempfile::tempdir().unwrap();
    let (_, slices) = volume(dir.path());
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let mut files = Vec::new();
    for (z, sl) in slices.iter().enumerate() {
        let stored = sl.iter().map(|&v| v as i64).collect();
        let mut img = Img::axial("1.2.77", 32, 28, 2.0 + 1.25 * z as f64, stored);
        img.pixel_spacing = [0.5, 0.5];
        img.instance = z as i64 + 1;
        let name = format!("IM{}", z + 1);
        write_img(&tmp.join(&name), &img);
        files.push((name.clone(), std::fs::read(tmp.join(&name)).unwrap()));
    }
    let reference = dir.path().join("ref.ply");
    extract(&tmp, &reference, &[]);
    let live = dir.path().join("live");
    std::fs::create_dir(&live).unwrap();
    let mesh = dir.path().join("live.ply");
    let child = spawn_follow(&live, &mesh, &["--slices", &N.to_string()]);
    let writer = slow_writer(live.clone(), files, 5, N - 1);
    let last_write = writer.join().unwrap();
    let lag = finish(child, last_write);
    assert!(
        std::fs::read(&mesh).unwrap() == std::fs::read(&reference).unwrap(),
        "the followed DICOM mesh differs from the finished folder's"
    );
    assert!(
        lag < Duration::from_secs(5),
        "the mesh came {lag:?} after the last slice"
    );
}

#[test]
fn a_growing_raw_file_meshes_like_the_finished_file() {
    let dir = tempfile::tempdir().unwrap();
    let (_, slices) = volume(dir.path());
    let bytes: Vec<u8> = slices
        .iter()
        .flatten()
        .flat_map(|&v| (v as u16).to_le_bytes())
        .collect();
    let full = dir.path().join("full.raw");
    std::fs::write(&full, &bytes).unwrap();
    let dims = format!("32,28,{N}");
    let layout = ["--dims", dims.as_str(), "--dtype", "u16"];
    let reference = dir.path().join("ref.ply");
    extract(&full, &reference, &layout);

    let live = dir.path().join("live.raw");
    let mesh = dir.path().join("live.ply");
    let child = spawn_follow(&live, &mesh, &layout);
    let writer = {
        let live = live.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(200));
            let mut f = std::fs::File::create(&live).unwrap();
            // Slice by slice, each in two writes that split it.
            for chunk in bytes.chunks(32 * 28 * 2) {
                f.write_all(&chunk[..700]).unwrap();
                f.flush().unwrap();
                std::thread::sleep(Duration::from_millis(30));
                f.write_all(&chunk[700..]).unwrap();
                f.flush().unwrap();
                std::thread::sleep(Duration::from_millis(30));
            }
            Instant::now()
        })
    };
    let last_write = writer.join().unwrap();
    let lag = finish(child, last_write);
    assert!(std::fs::read(&mesh).unwrap() == std::fs::read(&reference).unwrap());
    assert!(lag < Duration::from_secs(5), "{lag:?}");
}

#[test]
fn a_folder_that_stops_growing_times_out_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let (_, slices) = volume(dir.path());
    let live = dir.path().join("live");
    std::fs::create_dir(&live).unwrap();
    for (z, sl) in slices.iter().take(3).enumerate() {
        std::fs::write(live.join(format!("s{z}.tif")), tiff_bytes(sl)).unwrap();
    }
    let mesh = dir.path().join("m.ply");
    let started = Instant::now();
    let out = run(&[
        "extract",
        s(&live),
        "--follow",
        "--slices",
        "5",
        "--follow-timeout",
        "1",
        "--iso",
        ISO,
        "-o",
        s(&mesh),
    ]);
    assert_clean_failure(&out, 2, &["--follow", "slice 4", "within 1.0 s"]);
    assert!(started.elapsed() < Duration::from_secs(20));
    assert!(!mesh.exists(), "no mesh is left behind");
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 2, "only ref.nrrd and live/: {left:?}");

    // Refused before waiting: no --iso, no slice count, --close without value.
    let out = run(&["extract", s(&live), "--follow", "-o", s(&mesh)]);
    assert_clean_failure(&out, 2, &["--follow needs --iso"]);
    let out = run(&[
        "extract",
        s(&live),
        "--follow",
        "--iso",
        ISO,
        "-o",
        s(&mesh),
    ]);
    assert_clean_failure(&out, 2, &["--slices N"]);
    let out = run(&[
        "extract",
        s(&live),
        "--follow",
        "--slices",
        "3",
        "--iso",
        ISO,
        "--close",
        "-o",
        s(&mesh),
    ]);
    assert_clean_failure(&out, 2, &["--close=VALUE"]);
}

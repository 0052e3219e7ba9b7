//! The pipeline as steps (issue 18): `crease plan`, `slab` × N, `select` and
//! `stitch` write the bytes `crease extract` writes, for any slab split and
//! any order of the slab tasks; a slab task reads only its slices and halo
//! (a seek: raw, Zarr, a folder of TIFFs); steps are idempotent; a missing
//! or foreign step is a clear error and leaves no output.

mod common;

use common::run;
use std::path::{Path, PathBuf};
use std::process::Output;

/// A volume made by `crease synth`, and its isovalue.
struct Volume {
    path: String,
    iso: &'static str,
}

fn synth(dir: &Path, name: &str, args: &[&str]) -> String {
    let vol = dir.join(format!("{name}.nhdr"));
    let mut all = vec!["synth"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["-o", vol.to_str().unwrap()]);
    ok(&run(&all), "synth");
    vol.to_str().unwrap().to_string()
}

fn ok(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "crease {what}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The three volumes of the issue: sharp edges and corners on slab seams,
/// noise, a surface that leaves the volume.
fn volumes(dir: &Path) -> Vec<Volume> {
    // 30 cube slabs: 3 parts own 0..10, 10..20, 20..30; the box's top and
    // bottom faces (its 8 corners, its 8 horizontal edges) lie at z = 10 and
    // z = 20, on the seams; 2 and 5 parts cut through its sides.
    let seams = synth(
        dir,
        "seams",
        &[
            "box",
            "--dims",
            "24,24,31",
            "--size",
            "12,14,10",
            "--center",
            "11.5,12,15",
        ],
    );
    let noisy = synth(
        dir,
        "noisy",
        &[
            "block",
            "--dims",
            "40,40,32",
            "--spacing",
            "1,1,1.5",
            "--rotate",
            "45,45,0",
            "--noise",
            "300",
        ],
    );
    // A rotated prism taller than the volume: open at z = 0 and z = nz − 1.
    let open = synth(
        dir,
        "open",
        &[
            "prism", "--dims", "28,28,24", "--size", "16,16,60", "--rotate", "0,0,20",
        ],
    );
    vec![
        Volume {
            path: seams,
            iso: "15500",
        },
        Volume {
            path: noisy,
            iso: "15500",
        },
        Volume {
            path: open,
            iso: "15500",
        },
    ]
}

fn extract(v: &Volume, out: &Path, extra: &[&str]) {
    let mut args = vec![
        "extract",
        &v.path,
        "--iso",
        v.iso,
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    ok(&run(&args), "extract");
}

fn plan(v: &Volume, work: &Path, parts: usize, out: &Path, extra: &[&str]) -> Output {
    let parts = parts.to_string();
    let mut args = vec![
        "plan",
        &v.path,
        "--iso",
        v.iso,
        "--slabs",
        &parts,
        "--workdir",
        work.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    run(&args)
}

fn step(name: &str, work: &Path, extra: &[&str]) -> Output {
    let mut args = vec![name, "--workdir", work.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    run(&args)
}

fn slab(work: &Path, k: usize, threads: usize) -> Output {
    let (k, t) = (k.to_string(), threads.to_string());
    step("slab", work, &["--slab", &k, "--threads", &t])
}

/// plan, every slab in `order`, select, stitch; returns the mesh's bytes.
fn steps(v: &Volume, dir: &Path, parts: usize, order: &[usize], ext: &str) -> Vec<u8> {
    let work = dir.join(format!("work-{parts}"));
    let out = dir.join(format!("steps-{parts}.{ext}"));
    ok(&plan(v, &work, parts, &out, &[]), "plan");
    for (i, &k) in order.iter().enumerate() {
        ok(&slab(&work, k, 1 + i % 2), "slab");
    }
    ok(&step("select", &work, &["--threads", "2"]), "select");
    ok(&step("stitch", &work, &[]), "stitch");
    let leftovers: Vec<PathBuf> = std::fs::read_dir(&work)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap() != "plan.json")
        .collect();
    assert!(leftovers.is_empty(), "stitch left {leftovers:?}");
    std::fs::read(&out).unwrap()
}

#[test]
fn plan_slabs_select_stitch_write_the_bytes_of_extract_for_1_2_3_and_5_parts() {
    let dir = tempfile::tempdir().unwrap();
    for (i, v) in volumes(dir.path()).iter().enumerate() {
        let sub = dir.path().join(format!("v{i}"));
        std::fs::create_dir(&sub).unwrap();
        let reference = sub.join("extract.ply");
        extract(v, &reference, &["--threads", "2"]);
        let want = std::fs::read(&reference).unwrap();
        for (parts, order) in [
            (1, vec![0]),
            (2, vec![1, 0]),
            (3, vec![2, 0, 1]),
            (5, vec![3, 0, 4, 2, 1]),
        ] {
            let got = steps(v, &sub, parts, &order, "ply");
            assert!(
                got == want,
                "{}: {parts} parts (order {order:?}) differ from extract",
                v.path
            );
        }
    }
}

#[test]
fn every_mesh_format_is_stitched_as_extract_writes_it() {
    let dir = tempfile::tempdir().unwrap();
    let v = volumes(dir.path()).remove(0);
    for ext in ["off", "obj", "stl", "vtp"] {
        let reference = dir.path().join(format!("extract.{ext}"));
        extract(&v, &reference, &[]);
        let got = steps(&v, dir.path(), 3, &[1, 2, 0], ext);
        assert!(got == std::fs::read(&reference).unwrap(), ".{ext} differs");
    }
}

#[test]
fn options_of_extract_go_through_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    let v = volumes(dir.path()).remove(1);
    for extra in [&["--method", "dc"][..], &["--paper"], &["--no-merge"]] {
        let reference = dir.path().join("extract.ply");
        extract(&v, &reference, extra);
        let work = dir.path().join("w");
        let out = dir.path().join("steps.ply");
        ok(&plan(&v, &work, 3, &out, extra), "plan");
        for k in [2, 1, 0] {
            ok(&slab(&work, k, 2), "slab");
        }
        ok(&step("select", &work, &[]), "select");
        ok(&step("stitch", &work, &[]), "stitch");
        assert!(
            std::fs::read(&out).unwrap() == std::fs::read(&reference).unwrap(),
            "{extra:?} differs"
        );
        std::fs::remove_dir_all(&work).unwrap();
    }
}

#[test]
fn a_step_run_twice_writes_the_same_files() {
    let dir = tempfile::tempdir().unwrap();
    let v = volumes(dir.path()).remove(1);
    let work = dir.path().join("w");
    ok(&plan(&v, &work, 2, &dir.path().join("m.ply"), &[]), "plan");
    ok(&slab(&work, 1, 1), "slab");
    let first = std::fs::read(work.join("part-00001.bin")).unwrap();
    ok(&slab(&work, 1, 2), "slab again");
    assert_eq!(first, std::fs::read(work.join("part-00001.bin")).unwrap());
    ok(&slab(&work, 0, 2), "slab");
    ok(&step("select", &work, &[]), "select");
    let merge = std::fs::read(work.join("merge.bin")).unwrap();
    ok(&step("select", &work, &["--threads", "1"]), "select again");
    assert_eq!(merge, std::fs::read(work.join("merge.bin")).unwrap());
    // The plan again, with the same options: the same plan, accepted.
    ok(
        &plan(&v, &work, 2, &dir.path().join("m.ply"), &[]),
        "plan again",
    );
    ok(&step("stitch", &work, &["--keep"]), "stitch");
    let mesh = std::fs::read(dir.path().join("m.ply")).unwrap();
    ok(&step("stitch", &work, &[]), "stitch again");
    assert_eq!(mesh, std::fs::read(dir.path().join("m.ply")).unwrap());
    let names: Vec<_> = std::fs::read_dir(&work).unwrap().collect();
    assert_eq!(names.len(), 1, "only the plan is left");
}

#[test]
fn a_missing_or_foreign_step_is_a_clear_error_and_writes_no_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let v = volumes(dir.path()).remove(1);
    let work = dir.path().join("w");
    let out = dir.path().join("m.ply");
    ok(&plan(&v, &work, 3, &out, &[]), "plan");
    ok(&slab(&work, 0, 1), "slab");
    ok(&slab(&work, 2, 1), "slab");
    let sel = step("select", &work, &[]);
    assert_eq!(sel.status.code(), Some(2), "{}", stderr(&sel));
    assert!(
        stderr(&sel).contains("part-00001.bin is missing")
            && stderr(&sel).contains("crease slab --slab 1"),
        "{}",
        stderr(&sel)
    );
    ok(&slab(&work, 1, 1), "slab");
    let st = step("stitch", &work, &[]);
    assert_eq!(st.status.code(), Some(2), "{}", stderr(&st));
    assert!(stderr(&st).contains("crease select"), "{}", stderr(&st));
    assert!(!out.exists(), "no mesh without the selection");
    // A truncated part: refused, no mesh.
    ok(&step("select", &work, &[]), "select");
    let part = work.join("part-00002.bin");
    let bytes = std::fs::read(&part).unwrap();
    std::fs::write(&part, &bytes[..bytes.len() / 2]).unwrap();
    let st = step("stitch", &work, &[]);
    assert_eq!(st.status.code(), Some(2), "{}", stderr(&st));
    assert!(
        stderr(&st).contains("not a complete file"),
        "{}",
        stderr(&st)
    );
    assert!(!out.exists());
    // A slab that does not exist.
    let bad = slab(&work, 3, 1);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("parts 0 to 2"), "{}", stderr(&bad));
    // A part of another plan: refused.
    let other = dir.path().join("other");
    ok(&plan(&v, &other, 3, &out, &["--no-merge"]), "plan");
    ok(&slab(&other, 2, 1), "slab");
    std::fs::copy(other.join("part-00002.bin"), &part).unwrap();
    let sel = step("select", &work, &[]);
    assert_eq!(sel.status.code(), Some(2), "{}", stderr(&sel));
    assert!(stderr(&sel).contains("of plan"), "{}", stderr(&sel));
    // Another plan into a used work directory: refused, the plan kept.
    let again = plan(&v, &work, 2, &out, &[]);
    assert_eq!(again.status.code(), Some(2), "{}", stderr(&again));
    assert!(
        stderr(&again).contains("another plan"),
        "{}",
        stderr(&again)
    );
    // No plan at all.
    let none = step("select", &dir.path().join("nowhere"), &[]);
    assert_eq!(none.status.code(), Some(2));
    assert!(stderr(&none).contains("has no plan"), "{}", stderr(&none));
}

#[test]
fn bad_input_is_a_clear_error_and_leaves_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    let v = volumes(dir.path()).remove(1);
    let work = dir.path().join("w");
    let out = dir.path().join("m.ply");
    let missing = Volume {
        path: dir.path().join("nope.nhdr").display().to_string(),
        iso: "1",
    };
    let r = plan(&missing, &work, 2, &out, &[]);
    assert_eq!(r.status.code(), Some(2), "{}", stderr(&r));
    assert!(stderr(&r).contains("nope.nhdr"), "{}", stderr(&r));
    assert!(!work.join("plan.json").exists());
    for (parts, extra, says) in [
        (0, &[][..], "--slabs"),
        (40, &[], "--slabs"),
        (2, &["--method", "mc"], "--method mc"),
        (2, &["--edges", "e.ply"], "--edges"),
    ] {
        let r = plan(&v, &work, parts, &out, extra);
        assert_eq!(r.status.code(), Some(2), "{}", stderr(&r));
        assert!(stderr(&r).contains(says), "{says}: {}", stderr(&r));
        assert!(!work.join("plan.json").exists());
    }
    // The volume changed under the plan: its part refuses it.
    ok(&plan(&v, &work, 2, &out, &[]), "plan");
    synth(dir.path(), "noisy", &["box", "--dims", "20,20,20"]);
    let r = slab(&work, 0, 1);
    assert_eq!(r.status.code(), Some(2), "{}", stderr(&r));
    assert!(stderr(&r).contains("not the planned one"), "{}", stderr(&r));
    let names: Vec<_> = std::fs::read_dir(&work)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "nothing but the plan: {names:?}");
    // An output in a directory that does not exist: refused up front.
    let r = step("stitch", &work, &["-o", "/nonexistent/dir/m.ply"]);
    assert_eq!(r.status.code(), Some(2), "{}", stderr(&r));
    assert!(!out.exists());
}

/// Peak RSS of `crease slab --slab k` on `work`.
fn slab_rss(work: &Path, k: usize) -> u64 {
    let mut child = common::crease()
        .args(["slab", "--workdir", work.to_str().unwrap(), "--quiet"])
        .args(["--slab", &k.to_string(), "--threads", "1"])
        .spawn()
        .unwrap();
    let m = common::wait_measured(&mut child);
    assert_eq!(m.code, 0);
    m.max_rss_bytes
}

#[test]
fn a_slab_task_takes_the_memory_of_its_windows_not_of_the_depth() {
    let dir = tempfile::tempdir().unwrap();
    // The same 192×192 slices, 40 and 400 deep (one slice as f32 is 144 KiB:
    // 400 of them 56 MiB); the last part of each reads the whole volume.
    // zstd-compressed, so the input is decoded slice by slice (a memory-mapped
    // file's pages would count in the RSS as they are read).
    let mut peaks = Vec::new();
    for depth in [40, 400] {
        let dims = format!("192,192,{depth}");
        let size = format!("100,100,{}", depth * 2);
        let vol = synth(
            dir.path(),
            &format!("d{depth}"),
            &[
                "cylinder",
                "--dims",
                &dims,
                "--size",
                &size,
                "--compress",
                "zstd",
            ],
        );
        let v = Volume {
            path: vol,
            iso: "15500",
        };
        let work = dir.path().join(format!("w{depth}"));
        ok(&plan(&v, &work, 4, &dir.path().join("m.ply"), &[]), "plan");
        peaks.push(slab_rss(&work, 3));
    }
    let (shallow, deep) = (peaks[0], peaks[1]);
    assert!(
        deep < shallow + 6 * 1024 * 1024,
        "part 3 of 400 slices peaked at {deep} bytes, of 40 slices at {shallow}"
    );
}

/// Runs crease in `cwd`, which must succeed.
fn run_in(cwd: &Path, args: &[&str]) {
    let out = common::crease()
        .args(args)
        .current_dir(cwd)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    ok(&out, args[0]);
}

#[test]
fn relative_paths_and_a_gradient_file_are_the_plans_wherever_a_step_runs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    synth(
        d,
        "noisy",
        &["block", "--dims", "40,40,32", "--noise", "300"],
    );
    run_in(d, &["gradients", "noisy.nhdr", "-o", "g.nhdr", "--quiet"]);
    let common = ["--iso", "15500", "--gradients", "g.nhdr", "--quiet"];
    let mut args = vec!["extract", "noisy.nhdr", "-o", "x.ply"];
    args.extend_from_slice(&common);
    run_in(d, &args);
    let mut args = vec![
        "plan",
        "noisy.nhdr",
        "-o",
        "s.ply",
        "--slabs",
        "3",
        "--workdir",
        "w",
    ];
    args.extend_from_slice(&common);
    run_in(d, &args);
    // The later steps run elsewhere, naming the work directory absolutely.
    let work = d.join("w");
    let elsewhere = tempfile::tempdir().unwrap();
    let w = work.to_str().unwrap();
    for k in ["1", "2", "0"] {
        run_in(
            elsewhere.path(),
            &["slab", "--workdir", w, "--slab", k, "--quiet"],
        );
    }
    run_in(elsewhere.path(), &["select", "--workdir", w, "--quiet"]);
    run_in(elsewhere.path(), &["stitch", "--workdir", w, "--quiet"]);
    assert!(std::fs::read(d.join("s.ply")).unwrap() == std::fs::read(d.join("x.ply")).unwrap());
}

/// The samples of `raw` (u16, dims x, y, z) as an uncompressed Zarr v2
/// array at `dir`, `chunk_z` slices a chunk.
fn zarr_v2(raw: &[u8], dims: [usize; 3], dir: &Path, chunk_z: usize) {
    let [nx, ny, nz] = dims;
    std::fs::create_dir(dir).unwrap();
    let meta = format!(
        r#"{{"zarr_format": 2, "shape": [{nz}, {ny}, {nx}], "chunks": [{chunk_z}, {ny}, {nx}],
            "dtype": "<u2", "compressor": null, "fill_value": 0, "order": "C", "filters": null}}"#
    );
    std::fs::write(dir.join(".zarray"), meta).unwrap();
    let chunk = chunk_z * nx * ny * 2;
    for (c, bytes) in raw.chunks(chunk).enumerate() {
        let mut bytes = bytes.to_vec();
        bytes.resize(chunk, 0);
        std::fs::write(dir.join(format!("{c}.0.0")), bytes).unwrap();
    }
}

/// The samples of `raw` (u16 little endian, dims x, y, z) as a folder of
/// single-page TIFFs at `dir`, one per slice.
fn tiff_stack(raw: &[u8], dims: [usize; 3], dir: &Path) {
    use tiff::encoder::{colortype::Gray16, TiffEncoder};
    let [nx, ny, _] = dims;
    std::fs::create_dir(dir).unwrap();
    for (z, bytes) in raw.chunks(nx * ny * 2).enumerate() {
        let px: Vec<u16> = bytes
            .chunks_exact(2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
            .collect();
        let file = std::fs::File::create(dir.join(format!("s{z:04}.tif"))).unwrap();
        let mut enc = TiffEncoder::new(file).unwrap();
        enc.write_image::<Gray16>(nx as u32, ny as u32, &px)
            .unwrap();
    }
}

/// Pass 1 of part `k` through the library; the `done` of each slice it was
/// handed (progress events of the slices stage).
fn slab_slices_read(input: &str, work: &Path, k: usize) -> Vec<u64> {
    use std::sync::{Arc, Mutex};
    let seen = Arc::new(Mutex::new(Vec::new()));
    let s = Arc::clone(&seen);
    let x = crease::Extractor::new()
        .iso(15500.0)
        .threads(1)
        .on_progress(move |e| {
            if e.stage == crease::Stage::Slices {
                s.lock().unwrap().push(e.done);
            }
            true
        });
    x.slab(crease::Input::path(input), work, k).unwrap();
    let v = seen.lock().unwrap().clone();
    v
}

#[test]
fn a_slab_task_reads_only_its_slices_and_halo_and_writes_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 160 cube slabs in 4 parts of 40: the last part needs slices from ~85 on.
    let dims = [24, 24, 161];
    let nhdr = synth(
        d,
        "deep",
        &[
            "box",
            "--dims",
            "24,24,161",
            "--size",
            "12,14,130",
            "--rotate",
            "10,20,0",
        ],
    );
    let raw = std::fs::read(d.join("deep.raw")).unwrap();
    assert_eq!(raw.len(), dims.iter().product::<usize>() * 2);
    let zarr = d.join("deep.zarr");
    zarr_v2(&raw, dims, &zarr, 4);
    let zarr = zarr.to_str().unwrap().to_string();
    let tiffs = d.join("deep-tiff");
    tiff_stack(&raw, dims, &tiffs);
    let tiffs = tiffs.to_str().unwrap().to_string();
    for (i, input) in [&nhdr, &zarr, &tiffs].into_iter().enumerate() {
        let v = Volume {
            path: input.clone(),
            iso: "15500",
        };
        let want = d.join(format!("x{i}.ply"));
        extract(&v, &want, &[]);
        let work = d.join(format!("w{i}"));
        let out = d.join(format!("s{i}.ply"));
        ok(&plan(&v, &work, 4, &out, &[]), "plan");
        let mut handed = Vec::new();
        for k in [3, 1, 0, 2] {
            handed.push((k, slab_slices_read(input, &work, k)));
        }
        ok(&step("select", &work, &[]), "select");
        ok(&step("stitch", &work, &[]), "stitch");
        assert!(
            std::fs::read(&out).unwrap() == std::fs::read(&want).unwrap(),
            "{input}: the parts' mesh differs from extract's"
        );
        for (k, done) in handed {
            // Slices handed out are consecutive, up to the halo's end; the
            // later parts start well past slice 0.
            assert!(
                done.windows(2).all(|w| w[1] == w[0] + 1),
                "{input} part {k}"
            );
            let first = done[0];
            let last = *done.last().unwrap();
            assert!(
                last >= (40 * k as u64 + 40).min(160),
                "{input} part {k}: {done:?}"
            );
            if k == 0 {
                assert_eq!(first, 1, "{input}: part 0 reads from slice 0");
            } else {
                // Part 3 from past slice 72 (the damaged chunks below).
                assert!(
                    first > 1 && (k < 3 || first > 72),
                    "{input} part {k} was handed slices from {first} on"
                );
            }
        }
    }
    // The chunks and slice files before the last part's reach are never
    // read: garbage there fails part 0, not part 3.
    for c in 0..18 {
        std::fs::write(Path::new(&zarr).join(format!("{c}.0.0")), b"not a chunk").unwrap();
    }
    // (The first slice file gives the stack's format when it is opened.)
    for z in 1..72 {
        std::fs::write(
            Path::new(&tiffs).join(format!("s{z:04}.tif")),
            b"not a TIFF",
        )
        .unwrap();
    }
    for work in [d.join("w1"), d.join("w2")] {
        ok(&slab(&work, 3, 1), "slab 3 over damaged early slices");
        let out = slab(&work, 0, 1);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    }
}

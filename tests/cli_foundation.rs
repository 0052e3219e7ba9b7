//! The foundation through the binary: `synth` → `info` over a pipe in bounded
//! memory, ISO50 on the reference engine scan, and clean errors (exit 2, the
//! file named, no panic, no output left behind).

mod common;

use common::{assert_clean_failure, crease, run, run_ok, shared_data, wait_measured};
use std::process::Stdio;

const MB: u64 = 1_000_000;

#[test]
fn a_gibibyte_streams_from_synth_into_info_in_bounded_memory() {
    // 512×512×2048 u16 = 1 GiB through a pipe: neither process may hold it.
    let dims = "512,512,2048";
    let mut synth = crease()
        .args([
            "synth", "box", "--dims", dims, "--rotate", "10,20,30", "-o", "-",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let pipe = synth.stdout.take().unwrap();
    let mut info = crease()
        .args(["info", "-", "--dims", dims, "--dtype", "u16", "--json"])
        .stdin(pipe)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = String::new();
    use std::io::Read;
    info.stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    let mi = wait_measured(&mut info);
    let ms = wait_measured(&mut synth);
    assert_eq!((ms.code, mi.code), (0, 0));
    eprintln!(
        "peak RSS: synth {} MB, info {} MB",
        ms.max_rss_bytes / MB,
        mi.max_rss_bytes / MB
    );
    // Measured, max of 3 runs: synth 11.0 MB (10.9 MB with 16 threads), info
    // 5.9 MB, against the 1074 MB that pass through the pipe.
    assert!(
        ms.max_rss_bytes < 22 * MB,
        "synth peak RSS {}",
        ms.max_rss_bytes
    );
    assert!(
        mi.max_rss_bytes < 12 * MB,
        "info peak RSS {}",
        mi.max_rss_bytes
    );
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["dims"], serde_json::json!([512, 512, 2048]));
    let iso = v["iso50"].as_f64().unwrap();
    assert!((iso - 15500.0).abs() < 100.0, "iso50 {iso}");
    assert_eq!(v["min"].as_f64(), Some(1000.0));
    assert_eq!(v["max"].as_f64(), Some(30000.0));
}

#[test]
fn info_json_has_the_contract_fields() {
    let dir = tempfile::tempdir().unwrap();
    let vol = dir.path().join("v.nhdr");
    let out = run(&[
        "synth",
        "cylinder",
        "--dims",
        "24,20,16",
        "--spacing",
        "0.5,0.5,0.8",
        "-o",
        vol.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let out = run_ok(&["info", vol.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "dims",
        "spacing",
        "dtype",
        "min",
        "max",
        "iso50",
        "histogram",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["spacing"], serde_json::json!([0.5, 0.5, 0.8]));
    assert_eq!(v["dtype"], "u16");
    let text = run(&["info", vol.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("iso50") && text.contains("24 x 20 x 16"),
        "{text}"
    );
}

#[test]
fn info_finds_iso50_between_air_and_metal_on_the_engine() {
    let Some(data) = shared_data("info_finds_iso50_between_air_and_metal_on_the_engine") else {
        return;
    };
    let path = data.join("engine_crop/engine_crop_149x208x110_uint8.nhdr");
    let out = run(&["info", path.to_str().unwrap(), "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let iso = v["iso50"].as_f64().unwrap();
    // Air peak ~0–10, material peak ~135–150 (../shared/data/README.md).
    assert!((55.0..=85.0).contains(&iso), "engine iso50 {iso}");
    assert_eq!(v["dims"], serde_json::json!([149, 208, 110]));
}

fn write(dir: &std::path::Path, name: &str, bytes: &[u8]) -> String {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn bad_inputs_fail_cleanly_with_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let raw = write(d, "data.raw", &[0u8; 100]);
    let cases: Vec<(String, Vec<&str>)> = vec![
        (write(d, "trunc.nhdr", b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 10 10 10\nencoding: raw\ndata file: data.raw\n"), vec!["1000", "100 bytes", "data.raw"]),
        (write(d, "nosizes.nrrd", b"NRRD0004\ntype: uint8\ndimension: 3\nencoding: raw\n\n"), vec!["sizes"]),
        (write(d, "badsizes.nrrd", b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 x 4\nencoding: raw\n\n"), vec!["sizes"]),
        (write(d, "type.nrrd", b"NRRD0004\ntype: quaternion\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n"), vec!["type"]),
        (write(d, "rot.nhdr", b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 5 5 4\nspace dimension: 3\nspace directions: (0.7,0.7,0) (-0.7,0.7,0) (0,0,1)\nencoding: raw\ndata file: data.raw\n"), vec!["space directions", "unsupported"]),
        (write(d, "thin.nhdr", b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 100 1 1\nencoding: raw\ndata file: data.raw\n"), vec!["at least 2"]),
        (write(d, "gz.nrrd", b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\n\nthis is not gzip at all"), vec!["gzip"]),
    ];
    for (path, needles) in &cases {
        let out = run(&["info", path]);
        let mut all = needles.clone();
        let name = std::path::Path::new(path)
            .file_name()
            .unwrap()
            .to_str()
            .unwrap();
        if !name.starts_with("trunc") {
            all.push(name);
        }
        assert_clean_failure(&out, 2, &all);
    }
    // Raw data whose size does not match --dims.
    let out = run(&["info", &raw, "--dims", "4,4,4", "--dtype", "u8"]);
    assert_clean_failure(&out, 2, &["data.raw", "64", "100"]);
    // A corrupt zstd stream.
    let zst = write(
        d,
        "bad.raw.zst",
        b"\x28\xb5\x2f\xfd garbage garbage garbage",
    );
    let out = run(&["info", &zst, "--dims", "4,4,4", "--dtype", "u8"]);
    assert_clean_failure(&out, 2, &["bad.raw.zst"]);
}

#[test]
fn a_failed_synth_leaves_no_file_behind() {
    let dir = tempfile::tempdir().unwrap();
    let vol = dir.path().join("v.nhdr");
    let out = run(&[
        "synth",
        "box",
        "--dims",
        "1,10,10",
        "-o",
        vol.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, 2, &["dims"]);
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

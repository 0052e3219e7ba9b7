//! `crease compare` runs the five reconstructions of the paper's Table 5 and
//! reports their sharp-edge degree counts.

mod common;

use common::{run, run_ok};

/// `crease compare VOL --iso 15500 --truth TRUTH --json`, which must succeed.
fn compare_json(vol: &std::path::Path, truth: &std::path::Path) -> serde_json::Value {
    let out = run(&[
        "compare",
        vol.to_str().unwrap(),
        "--iso",
        "15500",
        "--truth",
        truth.to_str().unwrap(),
        "--json",
        "--quiet",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn compare_reports_the_five_reconstructions() {
    let dir = tempfile::tempdir().unwrap();
    let vol = dir.path().join("b.nhdr");
    let truth = dir.path().join("b.json");
    let out = run(&[
        "synth",
        "box",
        "--dims",
        "40,40,40",
        "--truth",
        truth.to_str().unwrap(),
        "-o",
        vol.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let v = compare_json(&vol, &truth);
    let rows = v["rows"].as_array().unwrap();
    let names: Vec<String> = rows
        .iter()
        .map(|r| {
            format!(
                "{}/{}",
                r["gradient"].as_str().unwrap(),
                r["method"].as_str().unwrap()
            )
        })
        .collect();
    assert_eq!(
        names,
        [
            "central/dc",
            "reliable/dc",
            "central/mergesharp",
            "reliable/mergesharp",
            "-/mc"
        ]
    );
    for r in rows {
        assert!(r["triangles"].as_u64().unwrap() > 1000);
    }
    let f = |r: &serde_json::Value, k: &str| {
        r["truth"][k].as_f64().unwrap_or_else(|| panic!("{k}: {r}"))
    };
    // On an axis-aligned box, RELIABLEGRAD + MERGESHARP reconstructs the 8 corners
    // and 12 edges exactly (measured: degree 2: 100, 3: 8, every corner matched,
    // all of the true length covered, nothing spurious).
    let rm = &rows[3];
    assert_eq!(rm["degree"]["3"], 8, "{rm}");
    assert_eq!(
        (&rm["degree"]["1"], &rm["degree"]["gt3"]),
        (&0.into(), &0.into())
    );
    assert_eq!(rm["degree_error"], 0, "{rm}");
    assert_eq!(rm["truth"]["corners_matched"], 8, "{rm}");
    assert!(f(rm, "edge_length_share") >= 0.99, "{rm}");
    assert!(f(rm, "spurious_edge_length") < 1.0, "{rm}");
    // Without MERGESHARP nothing is labelled sharp (DC with either gradient,
    // marching cubes rounds every edge off): no degree-3 vertex for 8 corners.
    for r in [&rows[0], &rows[1], &rows[4]] {
        assert_eq!(r["degree_error"], 8, "{r}");
        assert_eq!(r["truth"]["corners_matched"], 0, "{r}");
    }
    // Central differences + MERGESHARP gets the degree count right (error 0)
    // yet puts its sharp edges off the true ones: measured 0 corners matched and
    // 230 of its 230 length units spurious, against reliable's 0.
    let cm = &rows[2];
    assert_eq!(cm["degree_error"], 0, "{cm}");
    assert!(cm["truth"]["corners_matched"].as_u64().unwrap() < 8, "{cm}");
    assert!(
        f(cm, "spurious_edge_length") > f(rm, "spurious_edge_length") + 100.0,
        "central {cm} vs reliable {rm}"
    );
    assert!(
        f(cm, "edge_length_share") < f(rm, "edge_length_share"),
        "{cm}"
    );
    let text = run(&[
        "compare",
        vol.to_str().unwrap(),
        "--iso",
        "15500",
        "--quiet",
    ]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("| reliable | mergesharp |"));
}

#[test]
fn compare_refuses_stdin() {
    let out = run(&[
        "compare", "-", "--dims", "4,4,4", "--dtype", "u8", "--iso", "1",
    ]);
    common::assert_clean_failure(&out, 2, &["stdin"]);
}

/// The paper's Table 5 claim, RELIABLEGRAD + MERGESHARP best, on the demo
/// volume (the synth block at 45×45, spacing 1,1,1.5, σ 0.8, noise ±150) in
/// aggregate over four noise seeds and with the position-aware scores: its
/// corners are matched one to one within half a voxel more often than any other
/// row's, and less of its sharp-edge length is spurious than central
/// differences + MERGESHARP's. The degree error alone is not claimed: on one
/// seed central differences' count can come out lower while its degree-3
/// vertices sit beside the corners (2 of 16 matched on seed 7).
#[test]
fn reliable_mergesharp_finds_the_corners_of_the_demo_block_best() {
    let dir = tempfile::tempdir().unwrap();
    let p = |x: &std::path::PathBuf| x.to_str().unwrap().to_string();
    let mut matched = [0u64; 5];
    let mut spurious = [0f64; 5];
    for seed in ["2", "3", "5", "7"] {
        let vol = dir.path().join(format!("b{seed}.nhdr"));
        let truth = dir.path().join(format!("b{seed}.json"));
        let args = "synth block --dims 96,96,64 --spacing 1,1,1.5 --rotate 45,45,0 --blur 0.8 \
                    --noise 150 --seed";
        let mut synth: Vec<String> = args.split_whitespace().map(String::from).collect();
        synth.extend([
            seed.into(),
            "--truth".into(),
            p(&truth),
            "-o".into(),
            p(&vol),
        ]);
        let synth: Vec<&str> = synth.iter().map(String::as_str).collect();
        assert!(run(&synth).status.success());
        let v = compare_json(&vol, &truth);
        for (i, r) in v["rows"].as_array().unwrap().iter().enumerate() {
            matched[i] += r["truth"]["corners_matched"].as_u64().unwrap();
            spurious[i] += r["truth"]["spurious_edge_length"].as_f64().unwrap();
        }
    }
    let best = matched[3];
    for (i, &m) in matched.iter().enumerate().filter(|&(i, _)| i != 3) {
        assert!(
            best > m,
            "row {i} matched {m} ≥ {best} corners: {matched:?}"
        );
    }
    assert!(
        best >= 56,
        "reliable + mergesharp matched {best} of 64 corners"
    );
    assert!(
        spurious[3] < spurious[2],
        "spurious edge length: reliable {} vs central {}",
        spurious[3],
        spurious[2]
    );
}

#[test]
fn compare_without_iso_uses_iso50() {
    let dir = tempfile::tempdir().unwrap();
    let vol = dir.path().join("b.nhdr");
    run_ok(&[
        "synth",
        "box",
        "--dims",
        "20,20,20",
        "-o",
        vol.to_str().unwrap(),
    ]);
    let out = run(&["compare", vol.to_str().unwrap(), "--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("(ISO50"), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let iso = v["isovalue"].as_f64().unwrap();
    let info = run(&["info", vol.to_str().unwrap(), "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let suggested = info["iso50"].as_f64().unwrap();
    assert!(
        (suggested - iso).abs() <= 1e-3 * suggested.abs(),
        "{suggested} vs {iso}"
    );
}

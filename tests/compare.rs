//! `crease compare` runs the five reconstructions of the paper's Table 5 and
//! reports their sharp-edge degree counts.

mod common;

use common::run;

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
        assert!(r["degree_error"].is_u64());
    }
    // On an axis-aligned box, RELIABLEGRAD + MERGESHARP reconstructs the 8 corners
    // and 12 edges exactly; marching cubes rounds every edge off.
    let rm = &rows[3];
    assert_eq!(rm["degree"]["3"], 8);
    assert_eq!(rm["degree_error"], 0);
    assert!(rows[4]["degree_error"].as_u64().unwrap() > 0);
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

/// The paper's Table 5 ordering on the demo volume (the synth block at 45×45,
/// spacing 1,1,1.5, σ 0.8, noise ±150, seed 7): RELIABLEGRAD + MERGESHARP has
/// the lowest degree error of the five rows. (Across seeds the two MERGESHARP
/// rows trade places; the README gives the figures.)
#[test]
fn reliable_mergesharp_has_the_lowest_degree_error_on_the_demo_block() {
    let dir = tempfile::tempdir().unwrap();
    let vol = dir.path().join("b.nhdr");
    let truth = dir.path().join("b.json");
    let p = |x: &std::path::PathBuf| x.to_str().unwrap().to_string();
    let args = "synth block --dims 96,96,64 --spacing 1,1,1.5 --rotate 45,45,0 --blur 0.8 \
                --noise 150 --seed 7";
    let mut synth: Vec<String> = args.split_whitespace().map(String::from).collect();
    synth.extend(["--truth".into(), p(&truth), "-o".into(), p(&vol)]);
    let synth: Vec<&str> = synth.iter().map(String::as_str).collect();
    assert!(run(&synth).status.success());
    let v = compare_json(&vol, &truth);
    let errors: Vec<u64> = v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["degree_error"].as_u64().unwrap())
        .collect();
    let reliable_ms = errors[3];
    for (i, &e) in errors.iter().enumerate().filter(|&(i, _)| i != 3) {
        assert!(
            reliable_ms < e,
            "row {i} has degree error {e} ≤ {reliable_ms}: {errors:?}"
        );
    }
}

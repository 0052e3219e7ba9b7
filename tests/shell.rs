//! `crease completions SHELL` and `crease man [--out DIR]` through the CLI: the
//! scripts and pages name every subcommand and the options users reach for.

mod common;

use common::{run, run_ok};

const SUBCOMMANDS: [&str; 15] = [
    "synth",
    "info",
    "gradients",
    "extract",
    "plan",
    "slab",
    "select",
    "stitch",
    "edges",
    "demo",
    "compare",
    "render",
    "deviation",
    "completions",
    "man",
];

fn stdout_of(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn completion_scripts_name_every_subcommand_and_options() {
    for (shell, marker) in [
        ("bash", "complete -F"),
        ("zsh", "#compdef crease"),
        ("fish", "complete -c crease"),
    ] {
        let script = stdout_of(&["completions", shell]);
        assert!(script.contains(marker), "{shell}: no {marker:?}");
        for sub in SUBCOMMANDS {
            assert!(script.contains(sub), "{shell} script misses {sub}");
        }
        for opt in ["iso", "output", "spacing", "sharp-angle", "truth"] {
            assert!(script.contains(opt), "{shell} script misses --{opt}");
        }
    }
}

#[test]
fn unknown_shell_is_a_usage_error() {
    let out = run(&["completions", "tcsh"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
}

#[test]
fn man_page_on_stdout_lists_every_subcommand() {
    let page = stdout_of(&["man"]);
    assert!(page.contains(".TH crease 1"), "{page}");
    for sub in SUBCOMMANDS {
        assert!(page.contains(&format!("crease\\-{sub}(1)")), "misses {sub}");
    }
}

#[test]
fn man_out_writes_one_page_per_subcommand_with_its_options() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("man1");
    run_ok(&["man", "--out", out_dir.to_str().unwrap()]);
    let mut names: Vec<String> = std::fs::read_dir(&out_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut want: Vec<String> = SUBCOMMANDS
        .iter()
        .map(|s| format!("crease-{s}.1"))
        .collect();
    want.push("crease.1".into());
    want.sort();
    assert_eq!(
        names, want,
        "exactly one page per subcommand, no temporaries"
    );
    let page = |name: &str| std::fs::read_to_string(out_dir.join(name)).unwrap();
    let extract = page("crease-extract.1");
    assert!(extract.contains(".TH crease\\-extract 1") || extract.contains(".TH crease-extract 1"));
    for opt in [
        "\\-\\-iso",
        "\\-\\-output",
        "\\-\\-report",
        "\\-\\-memory\\-limit",
    ] {
        assert!(extract.contains(opt), "crease-extract.1 misses {opt}");
    }
    assert!(page("crease-synth.1").contains("\\-\\-dims"));
    assert!(page("crease-completions.1").contains("bash"));
}

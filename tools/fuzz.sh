#!/usr/bin/env bash
# Runs every cargo-fuzz target of fuzz/ one after the other (libFuzzer, one job
# each, so a shared machine keeps its other core) and prints, per target, the
# runs executed, the seconds fuzzed and the findings (crash/timeout/oom
# artifacts written in that run); seconds are libFuzzer's own count.
#
#   tools/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]      default 600 s, all targets
#
# Needs the nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`).
# The committed seeds are fuzz/corpus/<target>/ (read only); inputs libFuzzer
# finds go to $FUZZ_WORK/corpus/<target>/ (default /tmp/crease-fuzz-work), kept
# across runs so coverage accumulates. Every run is appended to
# $FUZZ_WORK/history.tsv (target, seconds, runs, findings) and the totals per
# target over all runs are printed at the end.
# Findings land in fuzz/artifacts/<target>/; reproduce one with
#   cargo +nightly fuzz run <target> fuzz/artifacts/<target>/<file>
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-600}
shift || true
all=(nrrd_header metaimage_header ply_reader nrrd_gzip raw_zstd extract vgi_header tiff_file file_names)
targets=("${@:-${all[@]}}")
work=${FUZZ_WORK:-/tmp/crease-fuzz-work}
mkdir -p "$work"
cargo +nightly fuzz build >/dev/null 2>"$work/build.log" || { cat "$work/build.log"; exit 1; }

printf '%-18s %10s %8s %9s\n' target runs seconds findings
for t in "${targets[@]}"; do
    mkdir -p "$work/corpus/$t" "fuzz/artifacts/$t"
    before=$(ls "fuzz/artifacts/$t" | wc -l)
    log="$work/$t.log"
    start=$(date +%s)
    # -jobs=1: one fuzzing process (its output goes to fuzz-0.log in $work);
    # -timeout: an input running longer than 10 s is a hang finding.
    (cd "$work" && rm -f fuzz-0.log &&
        cargo +nightly fuzz run --fuzz-dir "$OLDPWD/fuzz" "$t" "corpus/$t" "$OLDPWD/fuzz/corpus/$t" -- \
            -max_total_time="$secs" -jobs=1 -timeout=10 -rss_limit_mb=2048 \
            -artifact_prefix="$OLDPWD/fuzz/artifacts/$t/" -print_final_stats=1 \
            >/dev/null 2>&1 || true
        cp fuzz-0.log "$log" 2>/dev/null || true)
    took=$(grep -oE '^Done [0-9]+ runs in [0-9]+ second' "$log" | grep -oE '[0-9]+ second' | grep -oE '[0-9]+' | tail -1 || true)
    [ -n "$took" ] || took=$(( $(date +%s) - start ))
    runs=$(grep -oE '^stat::number_of_executed_units: *[0-9]+' "$log" | grep -oE '[0-9]+$' | tail -1 || true)
    [ -n "$runs" ] || runs=$(grep -oE '^#[0-9]+' "$log" | tail -1 | tr -d '#' || true)
    after=$(ls "fuzz/artifacts/$t" | wc -l)
    found=$((after - before))
    printf '%-18s %10s %8s %9s\n' "$t" "${runs:-?}" "$took" "$found"
    printf '%s\t%s\t%s\t%s\n' "$t" "$took" "${runs:-0}" "$found" >> "$work/history.tsv"
done
echo
echo "totals over every run recorded in $work/history.tsv:"
awk -F'\t' '{s[$1]+=$2; r[$1]+=$3; f[$1]+=$4} END {for (t in s) printf "%-18s %8d s %12d runs %4d findings\n", t, s[t], r[t], f[t]}' "$work/history.tsv" | sort

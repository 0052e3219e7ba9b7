#!/usr/bin/env python3
"""Regenerates the README's fidelity tables: the sweep (tools/sweep.py) with the
defaults, central-difference directions, the box window, --paper, --gradient
central and --method mc on the same cases (one case per core at a time), and the
real scans (engine, tooth, fandisk) with the defaults and --paper.

Usage: tools/readme_tables.py [N SEED] [--from DIR] [--keep DIR]
   N SEED     the sweep's size and seed (default 200 20261219, the README's)
   --from DIR read DIR/{defaults,central_dir,box,paper,central,mc}.jsonl instead of sweeping
   --keep DIR write those files there
crease comes from $BIN (default target/release/crease). Prints Markdown.
"""
import concurrent.futures
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import sweep  # noqa: E402

BOX = ["--scalar-ball", "0", "--max-curvature-share", "0"]
CONFIGS = [("defaults", []), ("central_dir", ["--gradient-direction", "central"]),
           ("box", BOX), ("paper", ["--paper"]),
           ("central", ["--gradient", "central"]), ("mc", ["--method", "mc"])]
LABELS = {"defaults": "crease (defaults)",
          "central_dir": "`--gradient-direction central` (central-difference directions)",
          "box": "`--scalar-ball 0 --max-curvature-share 0` (box window)", "paper": "`--paper` (the published method)",
          "central": "`--gradient central` (no RELIABLEGRAD)", "mc": "`--method mc` (marching cubes)"}
DATA = os.path.join(ROOT, "..", "shared", "data")


def pct(a, b):
    return f"{100.0 * a / b:.0f} %" if b else "-"


def headline(rows):
    ok = [r for r in rows if "error" not in r]
    sharp = [r for r in ok if not r["smooth_control"]]
    smooth = [r for r in ok if r["smooth_control"]]
    iso = [r for r in ok if r["spacing"] == "1,1,1"]
    ani = [r for r in ok if r["spacing"] != "1,1,1"]
    corners = sum(r["corners"] for r in sharp)
    matched = sum(r["corners_matched"] or 0 for r in sharp)
    cov = sweep.median([r["covered"] for r in sharp if r["covered"] is not None])
    spur = sweep.median([r["spurious"] for r in sharp if r["spurious"] is not None])
    sd = [r["surface_mean"] for r in ok if r["surface_mean"] is not None]
    return [
        f"{pct(sum(r['degree_error'] == 0 for r in iso), len(iso))}",
        f"{pct(sum(r['degree_error'] == 0 for r in ani), len(ani))}",
        f"{sum(r['degree_error'] for r in ok)}",
        f"{pct(matched, corners)}",
        f"{cov:.3f}" if cov is not None else "-",
        f"{100 * spur:.1f} %" if spur is not None else "-",
        f"{sum(sd) / len(sd):.3f}" if sd else "-",
        f"{sum(r['non_manifold'] or 0 for r in ok)}",
        f"{sum(r['folded'] or 0 for r in ok)}",
        f"{sum(1 for r in smooth if not r['sharp_edges'])}/{len(smooth)}",
    ]


def real_scans(binary, opts):
    """(name, figures) for the engine, tooth and fandisk with `opts`."""
    cases = [
        ("engine", "engine_crop/engine_crop_149x208x110_uint8.nhdr", ["--iso", "auto"], None),
        ("tooth", "tooth/tooth_103x94x161_uint16_be.nhdr", ["--iso", "auto"], None),
        ("fandisk", "fandisk_ct/fandisk_ctsim_170x91x157_uint16.nhdr", ["--iso", "600.5"],
         "fandisk_ct/fandisk.obj"),
    ]
    out = []
    with tempfile.TemporaryDirectory() as d:
        for name, vol, iso, truth in cases:
            rep = f"{d}/{name}.json"
            cmd = [binary, "extract", os.path.join(DATA, vol), *iso, "-o", f"{d}/{name}.ply",
                   "--edges", f"{d}/{name}-edges.ply", "--report", rep, "--quiet", *opts]
            if truth:
                cmd += ["--truth", os.path.join(DATA, truth)]
            subprocess.run(cmd, check=True)
            g = json.load(open(rep))["sharp_graph"]
            t = g.get("truth") or {}
            row = {
                "edges": g["edges"], "deg1": g["degree"]["1"], "deg3": g["degree"]["3"],
                "gt3": g["degree"]["gt3"], "non_manifold": g["mesh_edges"]["non_manifold_edges"],
            }
            if t:
                row.update(error=t["degree_error"], matched=t["corners_matched"],
                           corners=len(t["corners"]), covered=t["edge_length_share"],
                           spurious=t["spurious_edge_share"],
                           surface=t["surface"]["distance_mean_voxels"],
                           folded=t["surface"]["folded_triangles"])
            out.append((name, row))
    return out


def main():
    args = sys.argv[1:]
    src = keep = None
    if "--from" in args:
        i = args.index("--from")
        src = args[i + 1]
        del args[i:i + 2]
    if "--keep" in args:
        i = args.index("--keep")
        keep = args[i + 1]
        del args[i:i + 2]
    n, seed = (int(args[0]), int(args[1])) if len(args) >= 2 else (200, 20261219)
    binary = os.environ.get("BIN", os.path.join(ROOT, "target/release/crease"))
    results = {}
    for name, opts in CONFIGS:
        if src:
            rows = [json.loads(line) for line in open(os.path.join(src, f"{name}.jsonl"))]
        else:
            cases = [sweep.draw_case(seed, k, sweep.SHAPES) for k in range(n)]
            with tempfile.TemporaryDirectory() as d, \
                    concurrent.futures.ThreadPoolExecutor(os.cpu_count() or 1) as pool:
                rows = list(pool.map(lambda c: sweep.run_case(binary, c, d, opts), cases))
            if keep:
                os.makedirs(keep, exist_ok=True)
                with open(os.path.join(keep, f"{name}.jsonl"), "w") as f:
                    f.writelines(json.dumps(r) + "\n" for r in rows)
        results[name] = rows
    print(f"Sweep: `tools/sweep.py {n} {seed}` ({n} cases, "
          f"{sum(1 for r in results['defaults'] if r['smooth_control'])} smooth controls), "
          "each method on the same volumes:\n")
    print("| method | degree error 0, isotropic | … anisotropic | total degree error | "
          "corners matched ≤ 0.5 voxel | covered edge length (median) | spurious (median) | "
          "surface distance (mean, voxel) | non-manifold edges | folded triangles | "
          "smooth controls without sharp edges |")
    print("| --- " * 11 + "|")
    for name, _ in CONFIGS:
        print(f"| {LABELS[name]} | " + " | ".join(headline(results[name])) + " |")
    print()
    if os.path.isdir(DATA):
        print("Real scans (`--iso auto`; fandisk at 600.5 against its CAD mesh):\n")
        print("| scan | method | sharp edges | degree 1 / 3 / >3 | non-manifold | fandisk: "
              "degree error, corners matched, covered, spurious, surface mean, folded |")
        print("| --- | --- | --- | --- | --- | --- |")
        for label, opts in (("defaults", []), ("box window", BOX), ("`--paper`", ["--paper"])):
            for name, r in real_scans(binary, opts):
                extra = (f"{r['error']}, {r['matched']}/{r['corners']}, {100 * r['covered']:.1f} %, "
                         f"{100 * r['spurious']:.1f} %, {r['surface']:.3f}, {r['folded']}"
                         if "error" in r else "")
                print(f"| {name} | {label} | {r['edges']} | {r['deg1']} / {r['deg3']} / {r['gt3']} | "
                      f"{r['non_manifold']} | {extra} |")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""The fidelity sweep: N seeded random CT-like cases, meshed by `crease extract`, scored
against their exact truth, and summarised by shape and by spacing.

Usage: tools/sweep.py N SEED [--shapes a,b,...] [--jobs J] [--keep DIR] [--json OUT]
                              [--label NAME] [-- EXTRACT_OPTION ...]
   e.g. tools/sweep.py 200 4242                      # the defaults
        tools/sweep.py 200 4242 -- --paper           # the paper's exact method
        tools/sweep.py 200 4242 -- --method mc       # marching cubes on the same grid

Each case draws, from its own random stream (seed, case index): a shape; a pose
uniform on SO(3) (Shoemake's unit quaternion, passed to `crease synth --rotate` as the
equivalent x-then-y-then-z angles); spacing 1,1,1 / 1,1,1.5 / 1,1,2; point spread
sigma 0.6-1.2 voxel; uniform noise amplitude 0-2 % of the contrast; dtype u8, u16 or
f32. The same N and SEED always give the same cases, whatever the options after `--`,
so two runs compare method against method on identical volumes.

crease comes from $BIN (default target/release/crease, built if missing).
"""
import argparse
import json
import math
import os
import random
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SPACINGS = ["1,1,1", "1,1,1.5", "1,1,2"]
DTYPES = {"u8": (20.0, 200.0), "u16": (1000.0, 30000.0), "f32": (0.0, 1.0)}
SHAPES = ["box", "block", "cylinder", "flange", "octahedron", "prism", "rhombus",
          "tetrahedron", "lblock", "pocket", "drilled", "counterbore", "stack",
          "sphere", "ellipsoid", "torus", "blob"]
SIDE = 64  # grid points along x and y; z is scaled so the world box is a cube


def uniform_rotation(rng):
    """A rotation uniform on SO(3) (Shoemake 1992), as R = Rz(c) Ry(b) Rx(a) in degrees."""
    u1, u2, u3 = rng.random(), rng.random(), rng.random()
    a, b = math.sqrt(1 - u1), math.sqrt(u1)
    qx, qy = a * math.sin(2 * math.pi * u2), a * math.cos(2 * math.pi * u2)
    qz, qw = b * math.sin(2 * math.pi * u3), b * math.cos(2 * math.pi * u3)
    r = [
        [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
        [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
        [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
    ]
    ry = math.asin(max(-1.0, min(1.0, -r[2][0])))
    rx = math.atan2(r[2][1], r[2][2])
    rz = math.atan2(r[1][0], r[0][0])
    return [math.degrees(v) for v in (rx, ry, rz)]


def draw_case(seed, k, shapes):
    rng = random.Random(f"{seed}:{k}")
    shape = rng.choice(shapes)
    spacing = rng.choice(SPACINGS)
    dtype = rng.choice(list(DTYPES))
    bg, mat = DTYPES[dtype]
    sz = float(spacing.split(",")[2])
    return {
        "case": k,
        "shape": shape,
        "rotate": [round(v, 4) for v in uniform_rotation(rng)],
        "spacing": spacing,
        "dims": f"{SIDE},{SIDE},{int(round(SIDE / sz))}",
        "blur": round(rng.uniform(0.6, 1.2), 3),
        "noise": round(rng.uniform(0.0, 0.02) * (mat - bg), 4 if dtype == "f32" else 2),
        "dtype": dtype,
        "noise_seed": rng.randrange(1, 1 << 30),
    }


def run_case(binary, case, workdir, extract_opts):
    k = case["case"]
    vol, truth = f"{workdir}/c{k}.nhdr", f"{workdir}/c{k}.json"
    mesh, rep = f"{workdir}/c{k}.ply", f"{workdir}/c{k}.report.json"
    synth = [binary, "synth", case["shape"], "--dims", case["dims"], "--spacing", case["spacing"],
             "--rotate", ",".join(map(str, case["rotate"])), "--blur", str(case["blur"]),
             "--noise", str(case["noise"]), "--seed", str(case["noise_seed"]), "--dtype",
             case["dtype"], "--threads", "1", "--truth", truth, "-o", vol]
    r = subprocess.run(synth, capture_output=True, text=True)
    if r.returncode != 0:
        return dict(case, error="synth: " + r.stderr.strip()[:300])
    iso = json.load(open(truth))["isovalue"]
    ext = [binary, "extract", vol, "--iso", repr(iso), "-o", mesh, "--truth", truth,
           "--report", rep, "--threads", "1", "--quiet"] + extract_opts
    r = subprocess.run(ext, capture_output=True, text=True)
    if r.returncode != 0:
        return dict(case, error="extract: " + r.stderr.strip()[:300])
    info = subprocess.run([binary, "info", mesh, "--json"], capture_output=True, text=True)
    mesh_info = json.loads(info.stdout) if info.returncode == 0 else {}
    report = json.load(open(rep))
    out = dict(case, **score(report, mesh_info, json.load(open(truth))))
    for f in (vol, truth, mesh, rep, vol.replace(".nhdr", ".raw")):
        if not os.environ.get("SWEEP_KEEP") and os.path.exists(f):
            os.remove(f)
    return out


def score(report, mesh_info, truth):
    """The case's figures from the extract report (paper's degree error and the
    position-aware scores) and from `crease info` on the mesh (manifoldness)."""
    g = report.get("sharp_graph") or {}
    t = g.get("truth") or {}
    n_corners = len(truth.get("corners", []))
    matched = t.get("corners_matched")
    if matched is None:  # older reports: nearest degree>=3 vertex within 0.5 voxel
        matched = sum(1 for c in t.get("corners", [])
                      if c.get("distance_voxels") is not None and c["distance_voxels"] <= 0.5)
    share = t.get("edge_length_share")
    spurious = t.get("spurious_edge_share")
    surface = t.get("surface") or {}
    return {
        "degree_error": t.get("degree_error", g.get("degree_error")),
        "corners": n_corners,
        "corners_matched": matched,
        "edge_length": t.get("edge_length", 0.0),
        "covered": share,
        "spurious": spurious,
        "surface_mean": surface.get("distance_mean_voxels"),
        "surface_max": surface.get("distance_max_voxels"),
        "folded": surface.get("folded_triangles"),
        "unmatched": t.get("unmatched_graph_vertices"),
        "sharp_edges": g.get("edges"),
        "non_manifold": mesh_info.get("non_manifold_edges"),
        "boundary": mesh_info.get("boundary_edges"),
        "inconsistent": mesh_info.get("inconsistent_edges"),
        "smooth_control": n_corners == 0 and not truth.get("sharp_edges"),
    }


def median(xs):
    xs = sorted(x for x in xs if x is not None)
    if not xs:
        return None
    m = len(xs) // 2
    return xs[m] if len(xs) % 2 else 0.5 * (xs[m - 1] + xs[m])


def summarise(rows, key):
    groups = {}
    for r in rows:
        groups.setdefault(r[key], []).append(r)
    groups["all"] = rows
    lines = []
    head = (f"{key:12s} {'n':>4s} {'err0':>6s} {'errsum':>6s} {'corners':>9s} {'cov_med':>7s} "
            f"{'cov_min':>7s} {'spur%':>6s} {'sd_mean':>7s} {'sd_max':>6s} {'nonman':>6s} "
            f"{'bound':>5s} {'fold':>5s} {'smooth_ok':>9s}")
    lines.append(head)
    for name, rs in sorted(groups.items(), key=lambda kv: (kv[0] == "all", str(kv[0]))):
        ok = [r for r in rs if "error" not in r]
        errs = [r["degree_error"] for r in ok if r["degree_error"] is not None]
        nc = sum(r["corners"] for r in ok)
        mc = sum(r["corners_matched"] or 0 for r in ok)
        sharp = [r for r in ok if not r["smooth_control"]]
        smooth = [r for r in ok if r["smooth_control"]]
        cov = [r["covered"] for r in sharp if r["covered"] is not None]
        spur = [r["spurious"] for r in ok if r["spurious"] is not None]
        sdm = [r["surface_mean"] for r in ok if r["surface_mean"] is not None]
        sdx = [r["surface_max"] for r in ok if r["surface_max"] is not None]

        def fmt(v, f):
            return format(v, f) if v is not None else "-"
        smooth_ok = (f"{sum(1 for r in smooth if not r['sharp_edges'])}/{len(smooth)}"
                     if smooth else "-")
        lines.append(
            f"{str(name):12s} {len(rs):4d} "
            f"{fmt(100 * sum(e == 0 for e in errs) / len(errs) if errs else None, '5.0f')}% "
            f"{sum(errs):6d} {f'{mc}/{nc}':>9s} {fmt(median(cov), '7.3f')} "
            f"{fmt(min(cov) if cov else None, '7.3f')} "
            f"{fmt(100 * median(spur) if spur else None, '6.2f')} "
            f"{fmt(sum(sdm) / len(sdm) if sdm else None, '7.3f')} "
            f"{fmt(max(sdx) if sdx else None, '6.2f')} "
            f"{sum(r['non_manifold'] or 0 for r in ok):6d} {sum(r['boundary'] or 0 for r in ok):5d} "
            f"{fmt(sum(r['folded'] or 0 for r in ok) if any(r['folded'] is not None for r in ok) else None, '5d')} "
            f"{smooth_ok:>9s}"
            + (f"  ({len(rs) - len(ok)} failed)" if len(ok) < len(rs) else ""))
    return "\n".join(lines)


def main():
    argv = sys.argv[1:]
    extract_opts = []
    if "--" in argv:
        i = argv.index("--")
        argv, extract_opts = argv[:i], argv[i + 1:]
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("n", type=int)
    p.add_argument("seed", type=int)
    p.add_argument("--shapes", help="comma-separated subset of the synth shapes")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--json", help="write every case's figures here (one JSON object a line)")
    p.add_argument("--label", default=" ".join(extract_opts) or "defaults")
    a = p.parse_args(argv)
    binary = os.environ.get("BIN", os.path.join(ROOT, "target/release/crease"))
    if not os.path.exists(binary):
        subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    shapes = a.shapes.split(",") if a.shapes else SHAPES
    cases = [draw_case(a.seed, k, shapes) for k in range(a.n)]
    with tempfile.TemporaryDirectory(prefix="crease-sweep-") as d:
        workdir = os.environ.get("SWEEP_KEEP") or d
        os.makedirs(workdir, exist_ok=True)
        with ThreadPoolExecutor(max_workers=max(1, a.jobs)) as pool:
            rows = list(pool.map(lambda c: run_case(binary, c, workdir, extract_opts), cases))
    if a.json:
        with open(a.json, "w") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")
    for r in rows:
        if "error" in r:
            print(f"case {r['case']} ({r['shape']}): {r['error']}", file=sys.stderr)
    print(f"# sweep: {a.n} cases, seed {a.seed}, extract {a.label}")
    print(summarise(rows, "shape"))
    print()
    print(summarise(rows, "spacing"))
    iso = [r for r in rows if r["spacing"] == "1,1,1" and "error" not in r]
    ani = [r for r in rows if r["spacing"] != "1,1,1" and "error" not in r]
    for name, rs in (("isotropic", iso), ("anisotropic", ani)):
        sharp = [r for r in rs if not r["smooth_control"]]
        ok = sum(r["degree_error"] == 0 for r in sharp)
        print(f"degree error 0, {name}: {ok}/{len(sharp)}")
    return 1 if any("error" in r for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())

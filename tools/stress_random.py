#!/usr/bin/env python3
"""Random poses, spacings, noise and blur of the synth shapes (issue 5/8 check, not CI).

Usage: tools/stress_random.py [N] [SEED]   (crease from $BIN or target/release/crease)
For each of N volumes: synth a random shape, extract with 1 and 2 threads, and print the
degree error, non-manifold/boundary/inconsistent edges, cap flips, pockets closed,
completed corners, and whether the two meshes are byte-identical. Exit 1 on any failure
or difference.
"""
import hashlib, json, os, random, subprocess, sys, tempfile

n = int(sys.argv[1]) if len(sys.argv) > 1 else 16
random.seed(int(sys.argv[2]) if len(sys.argv) > 2 else 11)
B = os.environ.get("BIN", "target/release/crease")
shapes = ["block", "box", "octahedron", "flange", "cylinder"]
bad = 0
with tempfile.TemporaryDirectory() as d:
    for k in range(n):
        sh = random.choice(shapes)
        rot = ",".join(str(random.randint(0, 89)) for _ in range(3))
        sp = random.choice(["1,1,1", "1,1,1.5", "0.8,0.8,1.2"])
        noise = random.choice([0, 150, 400])
        blur = random.choice([0.6, 0.8, 1.2])
        dims = random.choice(["56,56,56", "64,48,40", "72,72,48"])
        vol, truth, rep = f"{d}/v{k}.nhdr", f"{d}/t{k}.json", f"{d}/r{k}.json"
        subprocess.run([B, "synth", sh, "--dims", dims, "--spacing", sp, "--rotate", rot,
                        "--noise", str(noise), "--blur", str(blur), "--seed", str(k),
                        "--truth", truth, "-o", vol], check=True, capture_output=True)
        digests = []
        for th in ("1", "2"):
            mesh = f"{d}/m{k}_{th}.ply"
            r = subprocess.run([B, "extract", vol, "--iso", "15500", "-o", mesh, "--truth", truth,
                                "--report", rep, "--threads", th, "--quiet"],
                               capture_output=True, text=True)
            if r.returncode != 0:
                print("FAIL", k, sh, r.stderr[:300])
                bad += 1
                break
            digests.append(hashlib.md5(open(mesh, "rb").read()).hexdigest())
        else:
            r = json.load(open(rep))
            s, m, e = r["sharp_graph"], r["mesh"], r["sharp_graph"]["mesh_edges"]
            same = digests[0] == digests[1]
            bad += not same
            print(f"{k:3d} {sh:10s} rot {rot:9s} spacing {sp:11s} noise {noise:3d} blur {blur} "
                  f"error {s['degree_error']:3d} non-manifold {m['non_manifold_edges']} "
                  f"boundary {e['boundary_edges']} flips {e['inconsistent_edges']} "
                  f"caps {m['cap_flips']} pockets {m['pockets_closed']} "
                  f"completed {r['selection']['completed_corners']} "
                  f"{'same' if same else 'DIFFERENT'} bytes 1/2 threads")
print("failures or differences:", bad)
sys.exit(1 if bad else 0)

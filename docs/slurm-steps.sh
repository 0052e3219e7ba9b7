#!/usr/bin/env bash
# crease on a Slurm cluster without Python: the steps of docs/distributed.md as
# one job array for pass 1 and two dependent jobs (documented, not run here).
#
#   docs/slurm-steps.sh SCAN.nhdr OUT.ply WORKDIR PARTS [extract options...]
#
# WORKDIR must be on storage every node sees (the parts go there; a part of a
# 512^3 u16 volume's surface takes a few MB). Each array task runs one slab
# part; Slurm's requeue of a lost task reruns it, and the rerun writes the
# same file (written under a temporary name, renamed when complete). The
# select and stitch jobs start when every task has succeeded (afterok).
set -euo pipefail
SCAN=$1 OUT=$2 WORK=$3 PARTS=$4
shift 4
# 1. The plan: parameters, isovalue (ISO50 unless --iso) and the slab split,
#    fixed once; every later step reads them from WORK/plan.json.
crease plan "$SCAN" --slabs "$PARTS" --workdir "$WORK" -o "$OUT" --quiet "$@"
# 2. Pass 1, one array task per slab part. Memory: one part's sliding windows
#    (see --memory-limit), not the volume's depth.
ARRAY=$(sbatch --parsable --array=0-$((PARTS - 1)) --cpus-per-task=4 --mem=4G \
  --requeue --job-name=crease-slab \
  --wrap "crease slab --workdir '$WORK' --slab \$SLURM_ARRAY_TASK_ID --threads 4 --quiet")
# 3. The global selection (small: the sharp candidates of every part).
SELECT=$(sbatch --parsable --dependency=afterok:$ARRAY --cpus-per-task=4 --mem=4G \
  --job-name=crease-select --wrap "crease select --workdir '$WORK' --threads 4 --quiet")
# 4. The stitch: the final pass over the parts in slab order, the mesh file
#    written atomically; the parts are removed afterwards (--keep keeps them).
sbatch --parsable --dependency=afterok:$SELECT --cpus-per-task=4 --mem=8G \
  --job-name=crease-stitch \
  --wrap "crease stitch --workdir '$WORK' --threads 4 --report '$OUT.json' --quiet"

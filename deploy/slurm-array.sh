#!/usr/bin/env bash
# Run a posebench suite as a Slurm job array: one shard per array task, then merge.
#
#   sbatch --array=0-7 deploy/slurm-array.sh suites/zero-shot-20.toml geometric runs/zs20
#   # when all tasks are done:
#   posebench merge runs/zs20/shard-* --out runs/zs20/merged
#
# Each task is an independent process with its own output folder; `merge` joins them
# deterministically (the merged metrics.json equals an unsharded run's, timings aside).
#SBATCH --job-name=posebench
#SBATCH --cpus-per-task=4
#SBATCH --mem=8G
#SBATCH --time=01:00:00
#SBATCH --output=posebench-%A_%a.log
set -euo pipefail
suite=${1:?suite file}
predictor=${2:?predictor id}
out=${3:?output folder}
n=${SLURM_ARRAY_TASK_COUNT:?run with sbatch --array}
i=${SLURM_ARRAY_TASK_ID:?run with sbatch --array}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}
posebench run "$suite" --predictor "$predictor" --shard "$i/$n" --resume --out "$out/shard-$i"

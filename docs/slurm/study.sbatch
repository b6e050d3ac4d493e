#!/bin/bash
# study.sbatch: a study as a Slurm job array of 8 shards (under sbatch), or its report
# (run as a plain script, as the report job of docs/training.md does).
#SBATCH --job-name=study
#SBATCH --array=0-7
#SBATCH --cpus-per-task=2
#SBATCH --time=24:00:00
#SBATCH --output=%x-%A_%a.out
set -euo pipefail
# The study, the same for every shard and the report (one of these lines):
study=(target/release/examples/uav_cpp study --seeds 10 --out runs/uav-study)
# study=(target/release/examples/cartpole study --seeds 20 --out runs/cartpole-study)
# study=(target/release/examples/pendulum study --seeds 20 --out runs/pendulum-study)
if [[ -n "${SLURM_ARRAY_TASK_ID:-}" ]]; then
    export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
    # N: the array's size, or $SHARDS when one task is submitted again alone.
    "${study[@]}" --shard "$SLURM_ARRAY_TASK_ID/${SHARDS:-$SLURM_ARRAY_TASK_COUNT}"
else
    "${study[@]}" --report-only
fi

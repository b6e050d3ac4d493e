#!/bin/bash
# train-mpi.sbatch: one training run over the tasks of a Slurm job, one MPI worker per
# task; the program and its options are the script's arguments.
#SBATCH --job-name=train-mpi
#SBATCH --ntasks=2
#SBATCH --time=24:00:00
#SBATCH --output=%x-%j.out
set -euo pipefail
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
mpirun -n "$SLURM_NTASKS" "$@"

#!/bin/bash
# One regime atlas computed by one multi-node MPI job under Slurm: rank 0 hands out the cells and
# writes the atlas, every other rank computes. Submit from the repository's root:
#
#     sbatch examples/slurm.sh
#     sbatch --export=ALL,JOB=$PWD/jobs/atlas_ah_omega.toml,OUT=/scratch/$USER/ah_omega.nc examples/slurm.sh
#
# A job that hits its time limit leaves a valid, partial atlas: submit the same script again and
# it computes only the cells not done (`rocksweep status "$OUT"` says how far it got).
# README.md, "Running on a cluster", says how to choose the number of ranks.
#SBATCH --job-name=rocksweep
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=32
#SBATCH --cpus-per-task=1
#SBATCH --time=01:00:00
#SBATCH --output=rocksweep-%j.log
set -euo pipefail

ROOT=${SLURM_SUBMIT_DIR:-$PWD}
# Absolute paths: ranks on other nodes may start in another directory.
JOB=${JOB:-$ROOT/jobs/atlas_ah_av_e0912.toml}
OUT=${OUT:-$ROOT/out/atlas_ah_av_e0912.nc}
VENV=${VENV:-$ROOT/.venv}

# module load python openmpi     # the site's Python and MPI (names differ between sites)
source "$VENV/bin/activate"      # see README.md: mpi4py built against the site MPI
# The compiled kernel, on the shared file system: compiled once below, loaded by every rank.
export ROCKSWEEP_NUMBA_CACHE=${ROCKSWEEP_NUMBA_CACHE:-$ROOT/.numba-cache}
# One thread per rank: the ranks are the parallelism.
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1

rocksweep cell --A_h 0 --t_end 1 > /dev/null   # compile the kernel here, not on every rank at once
srun python -m mpi4py -m rocksweep run "$JOB" --out "$OUT"
rocksweep status "$OUT"

#!/bin/bash
# One regime atlas computed by one multi-node MPI job under Slurm: the ranks split into groups of
# RANKS_PER_GROUP (one master handing out cells and writing its part of the atlas, the others
# computing); up to that many ranks, one group and one atlas file. Submit from the repository's root:
#
#     sbatch examples/slurm.sh
#     sbatch --export=ALL,JOB=$PWD/jobs/atlas_ah_omega.toml,OUT=/scratch/$USER/ah_omega.nc examples/slurm.sh
#
# A job that hits its time limit leaves a valid, partial atlas: submit the same script again and
# it computes only the cells not done (`rocksweep status "$OUT"` says how far it got).
# docs/cluster.md says how to choose the ranks, what an atlas in parts is, and what it costs.
# A finished atlas (in parts or not) becomes one compressed file with `rocksweep compact "$OUT"`.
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
# Ranks per group: one master keeps this many busy with room to spare (docs/cluster.md); above it
# the atlas is written in parts, one per group, in "$OUT.parts/", read whole through "$OUT".
RANKS_PER_GROUP=${RANKS_PER_GROUP:-64}

# module load python openmpi     # the site's Python and MPI (names differ between sites)
source "$VENV/bin/activate"      # see README.md: mpi4py built against the site MPI
# The compiled kernel, on the shared file system: compiled once below, loaded by every rank.
export ROCKSWEEP_NUMBA_CACHE=${ROCKSWEEP_NUMBA_CACHE:-$ROOT/.numba-cache}
# One thread per rank: the ranks are the parallelism.
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1

rocksweep cell --A_h 0 --t_end 1 > /dev/null   # compile the kernel here, not on every rank at once
# At the time limit Slurm sends SIGTERM: the run keeps every cell done and exits 143, and this
# shell, told to note the signal rather than die of it, still says how far the atlas got.
trap 'echo "slurm.sh: SIGTERM (time limit?): the atlas keeps every cell done; submit again to resume" >&2' TERM
set +e                           # a run stopped by the time limit must not skip the status below
srun python -m mpi4py -m rocksweep run "$JOB" --out "$OUT" --ranks_per_group "$RANKS_PER_GROUP"
status=$?
set -e
rocksweep status "$OUT"
exit "$status"

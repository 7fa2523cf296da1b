#!/bin/bash
# One regime atlas computed by one multi-node MPI job under PBS Pro / OpenPBS: the ranks split into groups
# of RANKS_PER_GROUP (one master handing out cells and writing its part of the atlas, the others
# computing); up to that many ranks, one group and one atlas file. Submit from the repository's root:
#
#     qsub examples/pbs.sh
#     qsub -v JOB=$PWD/jobs/atlas_ah_omega.toml,OUT=/scratch/$USER/ah_omega.nc examples/pbs.sh
#
# A job that hits its walltime leaves a valid, partial atlas: submit the same script again and it
# computes only the cells not done (`rocksweep status "$OUT"` says how far it got).
# docs/cluster.md says how to choose the ranks, what an atlas in parts is, and what it costs.
# A finished atlas (in parts or not) becomes one compressed file with `rocksweep compact "$OUT"`.
#PBS -N rocksweep
#PBS -l select=2:ncpus=32:mpiprocs=32
#PBS -l walltime=01:00:00
#PBS -j oe
set -euo pipefail

ROOT=${PBS_O_WORKDIR:-$PWD}
cd "$ROOT"
# Absolute paths: ranks on other nodes may start in another directory (often $HOME).
JOB=${JOB:-$ROOT/jobs/atlas_ah_av_e0912.toml}
OUT=${OUT:-$ROOT/out/atlas_ah_av_e0912.nc}
VENV=${VENV:-$ROOT/.venv}
# Ranks per group: one master keeps this many busy with room to spare (docs/cluster.md); above it
# the atlas is written in parts, one per group, in "$OUT.parts/", read whole through "$OUT".
RANKS_PER_GROUP=${RANKS_PER_GROUP:-64}
RANKS=${RANKS:-$(wc -l < "${PBS_NODEFILE:?submit this script with qsub}")}   # one rank per mpiprocs slot

# module load python openmpi     # the site's Python and MPI (names differ between sites)
# The site's mpiexec, found before the venv is activated: a venv made with the `[mpi]` extra holds
# the mpich wheel, whose own mpiexec would come first on PATH and start ranks that know nothing of
# PBS's nodes. On a cluster install mpi4py against the site MPI instead of the extra
# (README.md, "Running on a cluster": `pip install -e .`, then mpi4py built with the site's mpicc).
MPIEXEC=${MPIEXEC:-$(command -v mpiexec || true)}
source "$VENV/bin/activate"
if [[ -z "$MPIEXEC" ]]; then
    MPIEXEC=$(command -v mpiexec)
fi
if [[ "$MPIEXEC" == "$VENV"/* ]]; then
    echo "pbs.sh: warning: $MPIEXEC is the mpich wheel's, not the site's; it may not start ranks on" \
         "PBS's nodes (load the site MPI first, or set MPIEXEC)" >&2
fi
# The compiled kernel, on the shared file system: compiled once below, loaded by every rank.
export ROCKSWEEP_NUMBA_CACHE=${ROCKSWEEP_NUMBA_CACHE:-$ROOT/.numba-cache}
# One thread per rank: the ranks are the parallelism.
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1

rocksweep cell --A_h 0 --t_end 1 > /dev/null   # compile the kernel here, not on every rank at once
# At the walltime PBS sends SIGTERM to the job: the run keeps every cell done and exits 143, and
# this shell, told to note the signal rather than die of it, still says how far the atlas got.
trap 'echo "pbs.sh: SIGTERM (walltime?): the atlas keeps every cell done; submit again to resume" >&2' TERM
set +e                           # a run stopped by the walltime must not skip the status below
"$MPIEXEC" -n "$RANKS" python -m mpi4py -m rocksweep run "$JOB" --out "$OUT" --ranks_per_group "$RANKS_PER_GROUP"
status=$?
set -e
rocksweep status "$OUT"
exit "$status"

#!/usr/bin/env bash
# One shard of `proprio reproduce`, as a task of a job array: task k of an array 0-(N-1)
# computes shard k+1 of N into the shared output folder's cache and writes no report.
#
#   sbatch --array=0-$((N-1)) [SBATCH OPTIONS] scripts/slurm/reproduce.sbatch --out DIR [FLAGS]
#
# FLAGS are `proprio reproduce`'s (--quick, --only, --seed, ...): every shard and the report
# need the same. scripts/slurm/submit.sh submits this array and the report job after it.
# PROPRIO names the binary (default: `proprio` on PATH); the job inherits the submitting
# shell's environment (sbatch's default --export=ALL).
#SBATCH --job-name=proprio-shard
#SBATCH --output=%x-%A_%a.out
set -euo pipefail

if [ -z "${SLURM_ARRAY_TASK_ID:-}" ] || [ -z "${SLURM_ARRAY_TASK_COUNT:-}" ]; then
    echo "reproduce.sbatch: not a task of a job array (sbatch --array=0-\$((N-1)) ...)" >&2
    exit 2
fi
# Shard task id + 1 of N. N is the array's size, which numbers the shards 1..N only for an
# array 0-(N-1); PROPRIO_SHARDS=N sets it for a part of the array run again, e.g.
# PROPRIO_SHARDS=32 sbatch --array=4,7 reproduce.sbatch ... for shards 5/32 and 8/32.
if [ -n "${PROPRIO_SHARDS:-}" ]; then
    n=$PROPRIO_SHARDS
elif [ "${SLURM_ARRAY_TASK_MIN:-0}" != 0 ] || [ "${SLURM_ARRAY_TASK_STEP:-1}" != 1 ]; then
    echo "reproduce.sbatch: the array must be 0-(N-1) with step 1 (got" \
        "${SLURM_ARRAY_TASK_MIN:-?}-${SLURM_ARRAY_TASK_MAX:-?}:${SLURM_ARRAY_TASK_STEP:-?});" \
        "set PROPRIO_SHARDS=N to run some shards of N again" >&2
    exit 2
else
    n=$SLURM_ARRAY_TASK_COUNT
fi
shard="$((SLURM_ARRAY_TASK_ID + 1))/$n"
# As many threads as the job was given CPUs (otherwise proprio uses every core it sees).
threads=()
if [ -n "${SLURM_CPUS_PER_TASK:-}" ]; then
    threads=(--threads "$SLURM_CPUS_PER_TASK")
fi
echo "shard $shard of job ${SLURM_ARRAY_JOB_ID:-?} on $(hostname) at $(date -u +%FT%TZ)" >&2
# ${a[@]+"${a[@]}"}: an empty array under `set -u` in the bash of older clusters (< 4.4).
exec "${PROPRIO:-proprio}" ${threads[@]+"${threads[@]}"} reproduce --shard "$shard" "$@"

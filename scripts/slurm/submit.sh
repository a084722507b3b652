#!/usr/bin/env bash
# Submits a sharded `proprio reproduce` to Slurm: a job array of N shards
# (reproduce.sbatch), then the report (report.sbatch) with --dependency=afterok on the array,
# so that it starts once every shard has succeeded (and is cancelled if one fails).
#
#   scripts/slurm/submit.sh [--wait] N [SBATCH OPTION...] -- --out DIR [REPRODUCE FLAG...]
#
# e.g. scripts/slurm/submit.sh 32 --partition=cpu --time=2-00:00:00 --cpus-per-task=16 \
#          -- --out /shared/reproduce --seed 0
#
# The sbatch options (partition, account, time, CPUs, ...) go to both jobs; the reproduce
# flags to every shard and to the report alike. Prints the two job ids. With --wait it waits
# for the report job and exits 0 only if it completed: non-zero if a shard or the report
# failed. PROPRIO names the binary for the jobs (default: `proprio` on their PATH). Run it
# from the folder where the jobs' logs should go (proprio-shard-JOB_TASK.out,
# proprio-report-JOB.out).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)

usage() {
    # The comment at the top of this file.
    sed -n '2,/^[^#]/p' "$0" | sed -e '$d' -e 's/^# \{0,1\}//' >&2
    exit 2
}

wait=0
if [ "${1:-}" = --wait ]; then
    wait=1
    shift
fi
n=${1:-}
case "$n" in
'' | *[!0-9]*) usage ;;
esac
if [ "$n" -lt 1 ]; then
    echo "submit.sh: N must be at least 1" >&2
    exit 2
fi
shift
sbatch_opts=()
while [ $# -gt 0 ] && [ "$1" != -- ]; do
    sbatch_opts+=("$1")
    shift
done
if [ "${1:-}" != -- ]; then
    usage
fi
shift
if [ $# -eq 0 ]; then
    usage
fi

array=$(sbatch --parsable ${sbatch_opts[@]+"${sbatch_opts[@]}"} --array="0-$((n - 1))" \
    "$here/reproduce.sbatch" "$@")
array=${array%%;*}
report=$(sbatch --parsable ${sbatch_opts[@]+"${sbatch_opts[@]}"} --dependency="afterok:$array" \
    --kill-on-invalid-dep=yes "$here/report.sbatch" "$@")
report=${report%%;*}
echo "shards: job $array (array 0-$((n - 1)))"
echo "report: job $report (after every shard succeeded)"
[ "$wait" = 1 ] || exit 0

# `sbatch --wait` exits 0 for a job cancelled before it ran, so ask for the job's state.
state() {
    local s
    s=$(squeue -h -j "$1" -o %T 2>/dev/null || true)
    if [ -z "$s" ]; then
        s=$(scontrol show job "$1" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p')
    fi
    if [ -z "$s" ] && command -v sacct >/dev/null; then
        s=$(sacct -n -X -j "$1" -o State 2>/dev/null | head -n 1 | awk '{print $1}')
    fi
    echo "${s:-UNKNOWN}"
}
while :; do
    s=$(state "$report")
    case "$s" in
    PENDING | RUNNING | CONFIGURING | COMPLETING | SUSPENDED | REQUEUED | RESIZING) sleep 2 ;;
    COMPLETED)
        echo "report: completed"
        exit 0
        ;;
    *)
        echo "report: $s (shards: $(squeue -h -j "$array" -o '%i %T' 2>/dev/null | tr '\n' ' '))" >&2
        scontrol show job "$array" 2>/dev/null | grep -E 'JobId=|JobState=' >&2 || true
        exit 1
        ;;
    esac
done

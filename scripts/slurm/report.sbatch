#!/usr/bin/env bash
# The report of a sharded `proprio reproduce`: after every task of reproduce.sbatch's array
# (submit.sh makes it depend on the array with afterok), it finds every unit in the cache
# and writes report.md, results.json, results.csv and figures/; a missing unit is named and
# fails the job (--missing fail) rather than being computed here.
#
#   sbatch --dependency=afterok:ARRAY_JOB_ID scripts/slurm/report.sbatch --out DIR [FLAGS]
#
# FLAGS: the shards' own. PROPRIO names the binary (default: `proprio` on PATH).
#SBATCH --job-name=proprio-report
#SBATCH --output=%x-%j.out
set -euo pipefail

threads=()
if [ -n "${SLURM_CPUS_PER_TASK:-}" ]; then
    threads=(--threads "$SLURM_CPUS_PER_TASK")
fi
echo "report of job ${SLURM_JOB_ID:-?} on $(hostname) at $(date -u +%FT%TZ)" >&2
# ${a[@]+"${a[@]}"}: an empty array under `set -u` in the bash of older clusters (< 4.4).
exec "${PROPRIO:-proprio}" ${threads[@]+"${threads[@]}"} reproduce --missing fail "$@"

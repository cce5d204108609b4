#!/usr/bin/env bash
# The step after a job array (submit.sh runs it with --dependency=afterany:ARRAY_JOB, so it runs
# however the array's tasks ended): merges OUT/trials/*/result.json into OUT/results.jsonl,
# writes OUT/report.md and OUT/figures/, and writes OUT/missing.txt, the indices of the trials
# still without a valid result (empty when the experiment is complete). Exits 1 if any is
# missing, so the job shows as failed; resubmit those with `submit.sh EXPERIMENT OUT --missing`.
#
#   sbatch --dependency=afterany:JOB explore-report.sbatch EXPERIMENT OUT
#
# Environment: EXPLORE (the explore binary, default `explore` on PATH).
#SBATCH --job-name=explore-report
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
set -euo pipefail

[[ $# -eq 2 ]] || { echo "usage: sbatch --dependency=afterany:JOB $0 EXPERIMENT OUT" >&2; exit 2; }
experiment=$1
out=$2
explore=${EXPLORE:-explore}

status=0
"$explore" report "$out" || status=$?
"$explore" experiment "$experiment" --missing --out "$out" > "$out/missing.txt.tmp"
mv "$out/missing.txt.tmp" "$out/missing.txt"
missing=$(wc -l < "$out/missing.txt")
if ((missing > 0)); then
  echo "error: $missing trial(s) have no result (listed in $out/missing.txt); resubmit them with:" >&2
  echo "  deploy/slurm/submit.sh $experiment $out --missing" >&2
  exit 1
fi
exit "$status"

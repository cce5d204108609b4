#!/usr/bin/env bash
# One task of a Slurm job array over an experiment's trials: task k runs the trials in slots
# k*PACK .. k*PACK+PACK-1, one after another, each as `explore trial` writing OUT/trials/<index>/.
# Short trials are packed so that each array task runs long enough to be worth scheduling.
#
#   sbatch --array=0-$((TASKS-1)) explore-array.sbatch EXPERIMENT OUT [PACK [INDEX_FILE]]
#
# EXPERIMENT  the experiment file (absolute path, on a filesystem every node sees)
# OUT         the shared output directory (trials/<index>/ per trial; `explore report OUT` merges)
# PACK        trials per array task (default 1: task k runs trial k, `--index $SLURM_ARRAY_TASK_ID`)
# INDEX_FILE  optional: the trial indices to run, one per line (`explore experiment EXPERIMENT
#             --missing --out OUT` prints such a list); slot s is then the index on line s+1.
#             Without it, slot s is trial s.
# Environment: EXPLORE (the explore binary, default `explore` on PATH), EXPLORE_SHA256 (refuse
# to run if the experiment file's SHA-256 is not this), EXPLORE_ATTEMPTS (tries per trial,
# default 1). submit.sh sets all of these. A trial always runs (a requeued task reruns its pack:
# trials are deterministic, and result.json is replaced atomically at the end). A task whose
# trial fails exits 1 after running the rest of its pack, so Slurm records it as failed, and
# `--missing` lists the trial.
#SBATCH --job-name=explore-trials
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
set -uo pipefail

usage() { echo "usage: sbatch --array=0-N $0 EXPERIMENT OUT [PACK [INDEX_FILE]]" >&2; exit 2; }
[[ $# -ge 2 && $# -le 4 ]] || usage
experiment=$1
out=$2
pack=${3:-1}
index_file=${4:-}
explore=${EXPLORE:-explore}
attempts=${EXPLORE_ATTEMPTS:-1}
task=${SLURM_ARRAY_TASK_ID:?"SLURM_ARRAY_TASK_ID is not set: submit this script as a job array (sbatch --array=...)"}
[[ $pack =~ ^[1-9][0-9]*$ ]] || { echo "error: PACK must be a positive integer, not '$pack'" >&2; exit 2; }
[[ $attempts =~ ^[1-9][0-9]*$ ]] || { echo "error: EXPLORE_ATTEMPTS must be a positive integer, not '$attempts'" >&2; exit 2; }

if [[ -n $index_file ]]; then
  mapfile -t indices < "$index_file" || { echo "error: cannot read the index file $index_file" >&2; exit 2; }
else
  count=$("$explore" experiment "$experiment" --list | wc -l) || exit 2
  indices=()
  for ((i = 0; i < count; i++)); do indices+=("$i"); done
fi

sha_args=()
[[ -n ${EXPLORE_SHA256:-} ]] && sha_args=(--expect-sha256 "$EXPLORE_SHA256")
failed=0
first=$((task * pack))
for ((slot = first; slot < first + pack && slot < ${#indices[@]}; slot++)); do
  index=${indices[slot]}
  dir=$out/trials/$index
  mkdir -p "$dir"
  ok=0
  for ((attempt = 1; attempt <= attempts; attempt++)); do
    if "$explore" trial --experiment "$experiment" --index "$index" --out "$dir" \
        --attempt "$attempt" "${sha_args[@]}"; then
      ok=1
      break
    fi
    echo "trial $index: attempt $attempt of $attempts failed (host $(hostname), job ${SLURM_JOB_ID:-?})" >&2
  done
  [[ $ok == 1 ]] || failed=$((failed + 1))
done
if ((failed > 0)); then
  echo "error: $failed trial(s) of array task $task failed" >&2
  exit 1
fi

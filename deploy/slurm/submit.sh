#!/usr/bin/env bash
# Submits an experiment to Slurm: a job array running its trials (explore-array.sbatch, PACK
# trials per array task) into the shared directory OUT, and a report job that depends on the
# array (--dependency=afterany:) and runs `explore report OUT` (explore-report.sbatch).
#
#   deploy/slurm/submit.sh EXPERIMENT OUT [--pack N] [--missing] [--throttle N] [--attempts N]
#                          [--explore PATH] [-- SBATCH_OPTION...]
#
# --pack N      trials per array task (default 4): task k runs the k-th group of N trials
# --missing     resume: submit only the trials without a valid OUT/trials/<index>/result.json
#               (`explore experiment EXPERIMENT --missing --out OUT`)
# --throttle N  at most N array tasks at once (sbatch --array=...%N)
# --attempts N  tries per trial inside its task (default 1; --missing resubmits the rest)
# --explore P   the explore binary the jobs run (default: `explore` on PATH); it must be at the
#               same path on every node, as must EXPERIMENT and OUT
# after --       passed to both sbatch calls (e.g. --partition=short --time=01:00:00)
#
# Prints the trial count and `array=JOBID report=JOBID` on its last line. Needs sbatch on PATH
# (SLURM_CONF is honoured as usual).
set -euo pipefail

die() { echo "error: $*" >&2; exit 1; }
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
[[ $# -ge 2 ]] || die "usage: $0 EXPERIMENT OUT [--pack N] [--missing] [--throttle N] [--attempts N] [--explore PATH] [-- SBATCH_OPTION...]"
experiment=$1
out=$2
shift 2
pack=4
resume=0
throttle=
attempts=1
explore=${EXPLORE:-explore}
sbatch_extra=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --pack) pack=${2:?--pack needs a number}; shift 2 ;;
    --missing) resume=1; shift ;;
    --throttle) throttle=${2:?--throttle needs a number}; shift 2 ;;
    --attempts) attempts=${2:?--attempts needs a number}; shift 2 ;;
    --explore) explore=${2:?--explore needs a path}; shift 2 ;;
    --) shift; sbatch_extra=("$@"); break ;;
    *) die "unknown option '$1'" ;;
  esac
done
[[ $pack =~ ^[1-9][0-9]*$ ]] || die "--pack must be a positive integer, not '$pack'"
[[ $attempts =~ ^[1-9][0-9]*$ ]] || die "--attempts must be a positive integer, not '$attempts'"
[[ -z $throttle || $throttle =~ ^[1-9][0-9]*$ ]] || die "--throttle must be a positive integer, not '$throttle'"
[[ -f $experiment ]] || die "$experiment: no such experiment file"
command -v sbatch >/dev/null || die "sbatch is not on PATH (is this a Slurm submit host?)"
if [[ $explore == */* ]]; then
  [[ -x $explore ]] || die "--explore $explore: not an executable"
  explore=$(cd "$(dirname "$explore")" && pwd)/$(basename "$explore")
else
  command -v "$explore" >/dev/null || die "'$explore' is not on PATH: pass --explore PATH"
fi
experiment=$(cd "$(dirname "$experiment")" && pwd)/$(basename "$experiment")
mkdir -p "$out/slurm"
out=$(cd "$out" && pwd)

# The index list of this submission, kept beside the jobs' logs.
stamp=$(date +%Y%m%dT%H%M%S)-$$
index_file=$out/slurm/indices-$stamp.txt
if ((resume)); then
  "$explore" experiment "$experiment" --missing --out "$out" > "$index_file"
else
  "$explore" experiment "$experiment" --list | cut -f1 > "$index_file"
fi
count=$(wc -l < "$index_file")
if ((count == 0)); then
  echo "nothing to submit: every trial of $experiment has a result in $out"
  exit 0
fi
tasks=$(((count + pack - 1) / pack))
array=0-$((tasks - 1))${throttle:+%$throttle}

export EXPLORE=$explore EXPLORE_ATTEMPTS=$attempts
EXPLORE_SHA256=$(sha256sum "$experiment" | cut -d' ' -f1)
export EXPLORE_SHA256
array_id=$(sbatch --parsable --export=ALL --array="$array" --chdir="$out" \
  --output="$out/slurm/trials-%A_%a.out" "${sbatch_extra[@]}" \
  "$here/explore-array.sbatch" "$experiment" "$out" "$pack" "$index_file")
array_id=${array_id%%;*}
report_id=$(sbatch --parsable --export=ALL --dependency=afterany:"$array_id" --chdir="$out" \
  --output="$out/slurm/report-%j.out" "${sbatch_extra[@]}" \
  "$here/explore-report.sbatch" "$experiment" "$out")
report_id=${report_id%%;*}
echo "submitted $count trials of $(basename "$experiment") in $tasks array task(s) of up to $pack; logs in $out/slurm/"
echo "array=$array_id report=$report_id"

#!/usr/bin/env bash
# Starts a real one-node Slurm cluster (Debian's slurm-wlm and munge; configuration, state and
# spool in a temporary directory, ports away from Slurm's defaults), runs an experiment through
# submit.sh (job array + dependent report job), runs the same experiment with the local
# supervisor, and checks that every trial's trajectory_sha256 is the same. Then it removes one
# trial's result and tears another's, checks that `--missing` lists exactly those two,
# resubmits them with `submit.sh --missing` while one of them fails (the report job must fail
# and name it), resubmits again, and checks the shas. The cluster is torn down however the
# script ends.
#
#   deploy/slurm/test-slurm.sh [EXPERIMENT]      (default config/experiments/quick.toml)
#
# Needs root (slurmd runs jobs as root here) and the packages, which it installs with apt-get
# when they are missing. Without them it skips, saying why; under CI=true a skip is a failure.
# EXPLORE=PATH picks the explore binary; by default the newer of target/release/explore and
# target/debug/explore (under $CARGO_TARGET_DIR if set). SLURM_TEST_TIMEOUT_S bounds the wait
# for each submission (default 900). SLURM_TEST_PACK: trials per array task (default 3).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
repo=$(pwd)
export PATH=$PATH:/usr/sbin:/sbin # slurmctld, slurmd and munged live there
experiment=$repo/${1:-config/experiments/quick.toml}
timeout_s=${SLURM_TEST_TIMEOUT_S:-900}
pack=${SLURM_TEST_PACK:-3}

skip() {
  if [[ ${CI:-} == true ]]; then
    echo "FAIL (a skip is a failure under CI=true): $*" >&2
    exit 1
  fi
  echo "SKIP: $*" >&2
  exit 0
}
fail() { echo "FAIL: $*" >&2; exit 1; }
now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }

# --- the binary --------------------------------------------------------------------------------
if [[ -z ${EXPLORE:-} ]]; then
  target=${CARGO_TARGET_DIR:-$repo/target}
  for candidate in "$target/release/explore" "$target/debug/explore"; do
    if [[ -x $candidate && ( -z ${EXPLORE:-} || $candidate -nt ${EXPLORE:-} ) ]]; then
      EXPLORE=$candidate
    fi
  done
fi
[[ -n ${EXPLORE:-} && -x $EXPLORE ]] || fail "no explore binary: build it (cargo build --bins) or set EXPLORE=PATH"
echo "explore binary: $EXPLORE"
[[ -f $experiment ]] || fail "$experiment: no such experiment file"

# --- the packages ------------------------------------------------------------------------------
[[ $(id -u) == 0 ]] || skip "needs root (to install slurm-wlm and munge and to run slurmd)"
have_slurm() { command -v slurmctld && command -v slurmd && command -v sbatch && command -v munged; } >/dev/null
if ! have_slurm; then
  command -v apt-get >/dev/null || skip "slurm-wlm/munge are not installed and there is no apt-get"
  echo "installing slurm-wlm and munge"
  if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null; }; then
    skip "apt-get could not install slurm-wlm and munge"
  fi
  have_slurm || skip "slurm-wlm/munge installed but slurmctld, slurmd, sbatch or munged is missing"
fi

# --- the cluster -------------------------------------------------------------------------------
tmp=$(mktemp -d /tmp/explore-slurm-test.XXXXXX)
chmod 755 "$tmp" # munged wants every directory above its socket searchable by all
mkdir -p "$tmp"/{munge-key,munge,state,spool,log}
chmod 700 "$tmp/munge-key"
pids=()
cleanup() {
  local status=$?
  if [[ -n ${SLURM_CONF:-} ]] && [[ -S $tmp/munge/munge.socket ]]; then
    scancel --quiet --user="$(id -un)" 2>/dev/null || true
    for _ in $(seq 20); do
      [[ -z $(squeue -h 2>/dev/null) ]] && break
      sleep 0.5
    done
  fi
  # The daemons this script started, by their pid files, in reverse order.
  for pidfile in "$tmp/slurmd.pid" "$tmp/slurmctld.pid" "$tmp/munge/munged.pid"; do
    [[ -s $pidfile ]] && kill "$(cat "$pidfile")" 2>/dev/null || true
  done
  for pidfile in "$tmp/slurmd.pid" "$tmp/slurmctld.pid" "$tmp/munge/munged.pid"; do
    [[ -s $pidfile ]] || continue
    local pid
    pid=$(cat "$pidfile")
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
  done
  if [[ $status != 0 ]]; then
    for f in "$tmp"/log/*.log "$tmp"/slurm-out/slurm/*.out; do
      [[ -f $f ]] && { echo "--- $f (last 30 lines)"; tail -n 30 "$f"; } >&2
    done
  fi
  if [[ ${SLURM_TEST_KEEP:-} == 1 ]]; then echo "kept $tmp" >&2; else rm -rf "$tmp"; fi
  exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

port_free() { ! ss -Htln "sport = :$1" 2>/dev/null | grep -q .; }
ctld_port=
for p in 16817 17817 18817 19817 26817; do
  if port_free "$p" && port_free "$((p + 1))"; then ctld_port=$p; break; fi
done
[[ -n $ctld_port ]] || fail "no free port pair for slurmctld/slurmd"
node=$(hostname -s)
cpus=$(nproc)

dd if=/dev/urandom of="$tmp/munge-key/munge.key" bs=1024 count=1 status=none
chmod 400 "$tmp/munge-key/munge.key"
"$(command -v munged)" --key-file="$tmp/munge-key/munge.key" --socket="$tmp/munge/munge.socket" \
  --pid-file="$tmp/munge/munged.pid" --log-file="$tmp/log/munged.log" \
  --seed-file="$tmp/munge-key/munged.seed" || fail "munged did not start (see $tmp/log/munged.log)"

export SLURM_CONF=$tmp/slurm.conf
cat > "$SLURM_CONF" <<CONF
# Generated by deploy/slurm/test-slurm.sh: a one-node test cluster, no cgroups, no accounting.
ClusterName=explore-test
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$((ctld_port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$tmp/munge/munge.socket
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
MinJobAge=3600
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
slurmctld -f "$SLURM_CONF" || fail "slurmctld did not start"
slurmd -f "$SLURM_CONF" || fail "slurmd did not start"
for _ in $(seq 60); do
  [[ $(sinfo -h -o %T 2>/dev/null) == idle ]] && break
  sleep 0.5
done
[[ $(sinfo -h -o %T 2>/dev/null) == idle ]] || fail "the node did not become idle: $(sinfo 2>&1)"
echo "cluster up: $node, $cpus CPUs, slurmctld on port $ctld_port"

# Waits for job $1 to end (bounded), prints its final state.
job_state() { scontrol show job "$1" -o 2>/dev/null | grep -o 'JobState=[A-Z_]*' | cut -d= -f2; }
wait_job() {
  local deadline=$((SECONDS + timeout_s)) state
  while ((SECONDS < deadline)); do
    state=$(job_state "$1")
    case $state in
      COMPLETED | FAILED | CANCELLED | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY | BOOT_FAIL | DEADLINE | PREEMPTED)
        echo "$state"; return 0 ;;
    esac
    sleep 1
  done
  echo "TIMEOUT_WAITING"
}

sha_of() { grep -o '"trajectory_sha256": *"[0-9a-f]*"' "$1" | grep -o '[0-9a-f]\{64\}'; }

# --- the experiment through Slurm --------------------------------------------------------------
slurm_out=$tmp/slurm-out
started=$(now)
submitted=$(bash deploy/slurm/submit.sh "$experiment" "$slurm_out" --pack "$pack" --explore "$EXPLORE")
echo "$submitted"
report_id=$(tail -n 1 <<< "$submitted" | sed -n 's/.*report=\([0-9]*\).*/\1/p')
[[ -n $report_id ]] || fail "submit.sh printed no report job id"
state=$(wait_job "$report_id")
slurm_wall=$(elapsed "$started" "$(now)")
[[ $state == COMPLETED ]] || fail "the report job $report_id ended $state"
[[ -f $slurm_out/report.md ]] || fail "the report job wrote no report.md"
[[ ! -s $slurm_out/missing.txt ]] || fail "trials without a result after the Slurm run: $(tr '\n' ' ' < "$slurm_out/missing.txt")"
echo "slurm: $experiment in ${slurm_wall} s (submit to report done)"

# --- the same experiment with the local supervisor ---------------------------------------------
local_out=$tmp/local-out
started=$(now)
"$EXPLORE" experiment "$experiment" --out "$local_out" --workers "$cpus" --quiet > "$tmp/log/local.log" 2>&1 ||
  fail "the local supervisor failed: $(tail -n 5 "$tmp/log/local.log")"
local_wall=$(elapsed "$started" "$(now)")
echo "local: $experiment in ${local_wall} s ($cpus workers)"

# --- every trial's sha -------------------------------------------------------------------------
mapfile -t indices < <("$EXPLORE" experiment "$experiment" --list | cut -f1)
declare -A slurm_sha
mismatch=0
for i in "${indices[@]}"; do
  a=$(sha_of "$slurm_out/trials/$i/result.json") || fail "trial $i: no sha in the Slurm run's result.json"
  b=$(sha_of "$local_out/trials/$i/result.json") || fail "trial $i: no sha in the local run's result.json"
  slurm_sha[$i]=$a
  if [[ $a == "$b" ]]; then echo "trial $i: $a (same)"; else echo "trial $i: slurm $a, local $b (DIFFERENT)"; mismatch=1; fi
done
((mismatch == 0)) || fail "the Slurm and local runs differ"
echo "all ${#indices[@]} trials: the same trajectory_sha256 through Slurm and locally"

# --- resume: resubmit only what is missing -----------------------------------------------------
((${#indices[@]} >= 2)) || { echo "PASS"; exit 0; }
first=${indices[0]}
last=${indices[${#indices[@]} - 1]}
rm -f "$slurm_out/trials/$first/result.json"
echo '{"index": ' > "$slurm_out/trials/$last/result.json"
expected=$(printf '%s\n' "$first" "$last")
listed=$("$EXPLORE" experiment "$experiment" --missing --out "$slurm_out" 2>/dev/null)
[[ $listed == "$expected" ]] || fail "--missing listed '$listed', not trials $first and $last"
# First with trial $first failing on every attempt (the test hook of `explore trial`): its task
# fails, the report job fails and names it in missing.txt, trial $last is repaired.
started=$(now)
submitted=$(EXPLORE_TRIAL_FAULT="fail:$first" bash deploy/slurm/submit.sh "$experiment" "$slurm_out" \
  --missing --pack "$pack" --explore "$EXPLORE")
echo "$submitted"
grep -q "submitted 2 trials" <<< "$submitted" || fail "the resubmission is not of 2 trials"
report_id=$(tail -n 1 <<< "$submitted" | sed -n 's/.*report=\([0-9]*\).*/\1/p')
state=$(wait_job "$report_id")
[[ $state == FAILED ]] || fail "with trial $first failing, the report job $report_id ended $state, not FAILED"
[[ $(cat "$slurm_out/missing.txt") == "$first" ]] || fail "missing.txt is '$(cat "$slurm_out/missing.txt")', not trial $first"
[[ $(sha_of "$slurm_out/trials/$last/result.json") == "${slurm_sha[$last]}" ]] || fail "trial $last: another sha after the resubmission"
echo "resume: with trial $first failing, the report job failed and listed it; trial $last rerun, same sha"
# Then the one still missing.
submitted=$(bash deploy/slurm/submit.sh "$experiment" "$slurm_out" --missing --pack "$pack" --explore "$EXPLORE")
echo "$submitted"
grep -q "submitted 1 trials" <<< "$submitted" || fail "the second resubmission is not of 1 trial"
report_id=$(tail -n 1 <<< "$submitted" | sed -n 's/.*report=\([0-9]*\).*/\1/p')
state=$(wait_job "$report_id")
resume_wall=$(elapsed "$started" "$(now)")
[[ $state == COMPLETED ]] || fail "the second resubmission's report job $report_id ended $state"
[[ $(sha_of "$slurm_out/trials/$first/result.json") == "${slurm_sha[$first]}" ]] || fail "trial $first: another sha after the resubmission"
[[ -z $("$EXPLORE" experiment "$experiment" --missing --out "$slurm_out" 2>/dev/null) ]] || fail "trials still missing"
echo "resume: trial $first rerun, same sha; nothing missing (both resubmissions: ${resume_wall} s)"
echo "PASS: slurm ${slurm_wall} s, local ${local_wall} s, resume ${resume_wall} s, ${#indices[@]} trials"

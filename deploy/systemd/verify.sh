#!/usr/bin/env bash
# Checks deploy/systemd/: (1) `systemd-analyze verify` on every unit (the template as each of its
# four instances), which must pass without a single warning; verify also needs each ExecStart
# binary to exist, so the units are copied to a temporary directory with /usr/local/bin/
# pointing at the built binaries. zenohd (the router's ExecStart, /usr/bin/zenohd) is not built
# here: unless it is installed, a stand-in executable takes its place, so for the router unit
# only the unit itself is verified, not zenohd's flags. (2) Every explore ExecStart, with %i,
# %S, %d and ${VAR} filled in from the example env files, parses with the real binary
# (`... --help` exits 0), so the flags the units pass exist. (3) The four node command lines,
# so expanded, run a trial with a launcher (`explore run --deploy processes --external-nodes`)
# on loopback. (4) A unit with a misspelt key and one whose binary is missing must fail the
# same checks, so the checks can fail.
#
#   deploy/systemd/verify.sh     (EXPLORE_BIN_DIR=DIR picks the binaries; default: the newer
#                                 of target/release and target/debug)
# Without systemd-analyze it skips, saying why; under CI=true a skip is a failure.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
repo=$(pwd)
src=$repo/deploy/systemd
nodes=(sensor drive slam explorer)

skip() {
  if [[ ${CI:-} == true ]]; then echo "FAIL (a skip is a failure under CI=true): $*" >&2; exit 1; fi
  echo "SKIP: $*" >&2
  exit 0
}
fail() { echo "FAIL: $*" >&2; exit 1; }
command -v systemd-analyze >/dev/null || skip "systemd-analyze is not installed"

target=${CARGO_TARGET_DIR:-$repo/target}
if [[ -z ${EXPLORE_BIN_DIR:-} ]]; then
  for d in "$target/release" "$target/debug"; do
    if [[ -x $d/explore && ( -z ${EXPLORE_BIN_DIR:-} || $d/explore -nt ${EXPLORE_BIN_DIR:-}/explore ) ]]; then
      EXPLORE_BIN_DIR=$d
    fi
  done
fi
[[ -n ${EXPLORE_BIN_DIR:-} ]] || fail "no built explore binaries: cargo build --bins, or set EXPLORE_BIN_DIR"
for b in explore "${nodes[@]/#/explore-}"; do
  [[ -x $EXPLORE_BIN_DIR/$b ]] || fail "$EXPLORE_BIN_DIR/$b is missing: cargo build --bins"
done

tmp=$(mktemp -d /tmp/explore-systemd-verify.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/bin" "$tmp/units"
for b in explore "${nodes[@]/#/explore-}"; do ln -s "$(cd "$EXPLORE_BIN_DIR" && pwd)/$b" "$tmp/bin/$b"; done
if [[ -x /usr/bin/zenohd ]]; then
  ln -s /usr/bin/zenohd "$tmp/bin/zenohd"
  echo "zenohd: the installed /usr/bin/zenohd"
else
  printf '#!/bin/sh\nexit 0\n' > "$tmp/bin/zenohd"
  chmod +x "$tmp/bin/zenohd"
  echo "zenohd: not installed; a stand-in takes its place (its flags are not checked)"
fi
units=()
for f in "$src"/*.service "$src"/*.target; do
  name=$(basename "$f")
  sed "s|/usr/local/bin/|$tmp/bin/|g; s|/usr/bin/zenohd|$tmp/bin/zenohd|g" "$f" > "$tmp/units/$name"
  if [[ $name == *@.service ]]; then
    for n in "${nodes[@]}"; do units+=("$tmp/units/${name%@.service}@$n.service"); done
  else
    units+=("$tmp/units/$name")
  fi
done

# Runs systemd-analyze verify on $@; fails (returns 1) on a non-zero status or any output.
verify() {
  local out status=0
  out=$(cd "$tmp/units" && systemd-analyze verify --man=no "$@" 2>&1) || status=$?
  if [[ $status != 0 || -n $out ]]; then
    printf '%s\n' "$out" >&2
    return 1
  fi
}

# (1) systemd-analyze verify.
verify "${units[@]}" || fail "systemd-analyze verify reported the problems above"
echo "systemd-analyze verify: ${#units[@]} units clean: $(for u in "${units[@]}"; do printf '%s ' "$(basename "$u")"; done)"

# (2) The flags of every explore ExecStart, as systemd would expand them.
python3 - "$tmp/bin" "$src" "${nodes[@]}" <<'PY'
import pathlib, re, shlex, subprocess, sys
bin_dir, src, nodes = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), sys.argv[3:]
problems, checked = [], 0

def env_file(path):
    env = {}
    for line in path.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            k, v = line.split("=", 1)
            env[k] = v
    return env

for unit in sorted(src.glob("*.service")):
    text = unit.read_text()
    execs = re.findall(r"^ExecStart=(.*)$", text, re.M)
    envs = {}
    for f in re.findall(r"^EnvironmentFile=-?(.*)$", text, re.M):
        example = src / pathlib.Path(f).name
        if not example.is_file():
            problems.append(f"{unit.name}: EnvironmentFile {f} has no example {example.name} here")
            continue
        envs.update(env_file(example))
    instances = nodes if unit.name.endswith("@.service") else [None]
    for line in execs:
        for inst in instances:
            cmd = line.replace("%i", inst or "").replace("%S", "/var/lib").replace("%H", "host")
            cmd = cmd.replace("%d", str(bin_dir.parent / "credentials"))
            missing = [v for v in re.findall(r"\$\{(\w+)\}", cmd) if v not in envs]
            if missing:
                problems.append(f"{unit.name}: ExecStart uses ${{{missing[0]}}}, which its env file does not set")
                continue
            cmd = re.sub(r"\$\{(\w+)\}", lambda m: envs[m.group(1)], cmd)
            argv = shlex.split(cmd)
            exe = pathlib.Path(argv[0]).name
            if not exe.startswith("explore"):
                continue
            if inst:
                with open(bin_dir.parent / "node-commands", "a") as f:
                    f.write(shlex.join([str(bin_dir / exe), *argv[1:]]) + "\n")
            run = subprocess.run([str(bin_dir / exe), *argv[1:], "--help"], capture_output=True, text=True)
            checked += 1
            if run.returncode != 0:
                problems.append(f"{unit.name} ({inst or '-'}): {' '.join(argv)}: {run.stderr.strip()}")
if problems:
    print("\n".join("FAIL: " + p for p in problems), file=sys.stderr)
    sys.exit(1)
print(f"ExecStart flags: {checked} explore command lines parse with the built binaries")
PY

# (3) The node units run a trial: their four command lines as systemd would start them (from
# the example node.env), against a launcher with --external-nodes whose embedded router listens
# where EXPLORE_ROUTER points (a free loopback port here); the trial must end normally.
port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
example_router=$(sed -n 's/^EXPLORE_ROUTER=//p' "$src/node.env")
trial=$(sed -n 's/^EXPLORE_TRIAL=//p' "$src/node.env")
robot=$(sed -n 's/^EXPLORE_ROBOT=//p' "$src/node.env")
node_pids=()
stop_nodes() { for p in "${node_pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap 'stop_nodes; rm -rf "$tmp"' EXIT
# The trial key, where systemd puts the unit's credential (%d): the launcher gets the same file.
mkdir -p "$tmp/credentials"
"$tmp/bin/explore" trial-key "$tmp/credentials/trial.key" > /dev/null
"$tmp/bin/explore" run --deploy processes --listen "tcp/127.0.0.1:$port" --external-nodes \
  --trial-key-file "$tmp/credentials/trial.key" \
  --trial "$trial" --robot "$robot" --world cave --sim-time-cap-s 20 --out "$tmp/trial" --quiet \
  > "$tmp/launcher.log" 2>&1 &
launcher=$!
# On a robot a node that finds no router exits and systemd starts it again 2 s later
# (Restart=always); here the nodes start once the launcher's router listens.
for _ in $(seq 100); do
  ss -Htln "sport = :$port" | grep -q . && break
  kill -0 "$launcher" 2>/dev/null || break
  sleep 0.1
done
while read -r line; do
  eval "set -- $line"
  "${@//$example_router/tcp/127.0.0.1:$port}" > "$tmp/node-$(basename "$1").log" 2>&1 &
  node_pids+=($!)
done < "$tmp/node-commands"
((${#node_pids[@]} == ${#nodes[@]})) || fail "expected ${#nodes[@]} node command lines, got ${#node_pids[@]}"
status=0
timeout 300 tail --pid="$launcher" -f /dev/null || status=timeout
wait "$launcher" || status=$?
if [[ $status != 0 ]]; then
  tail -n 5 "$tmp"/*.log >&2
  fail "the launcher with the node units' command lines ended with status $status"
fi
for p in "${node_pids[@]}"; do
  wait "$p" || fail "a node started as its unit would ended with status $? (logs: $(tail -n 2 "$tmp"/node-*.log))"
done
node_pids=()
grep -q '"termination"' "$tmp/trial/summary.json" || fail "the trial wrote no summary.json"
echo "node units: ${#nodes[@]} nodes started from their ExecStart ran trial '$trial' with a launcher ($(grep -o '"termination": *"[a-z_]*"' "$tmp/trial/summary.json"))"

# (4) The checks can fail.
sed 's/^Restart=always/Restrat=always/' "$tmp/units/explore-worker.service" > "$tmp/units/broken-key.service"
if verify broken-key.service 2>/dev/null; then fail "verify passed a unit with a misspelt key"; fi
sed "s|$tmp/bin/explore |$tmp/bin/explore-missing |" "$tmp/units/explore-worker.service" > "$tmp/units/broken-exec.service"
if verify broken-exec.service 2>/dev/null; then fail "verify passed a unit whose binary does not exist"; fi
echo "self-test: a misspelt key and a missing binary are caught"
echo "PASS: deploy/systemd"

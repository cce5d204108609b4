#!/usr/bin/env bash
# deploy/zenoh/verify.sh: router.json5 as zenohd reads it. A router of the zenoh version in
# Cargo.lock that is not ours (Eclipse's Python binding, eclipse-zenoh from PyPI, opened from
# router.json5 in router mode: the zenoh core zenohd runs, with zenohd's default features, TLS
# included) on loopback, with certificates from make-test-certs.sh; then through it:
#   1. a trial with --deploy processes, the launcher and the nodes as their roles: the
#      trajectory of the in-process run;
#   2. `explore watch` as the monitor role follows a trial to its end;
#   3. a client with the monitor's certificate and a wrong password is refused.
# Uses the binaries cargo built (the newer of target/release and target/debug), and the
# virtualenv of deploy/k8s/validate.sh ($K8S_VALIDATE_VENV, default target/k8s-validate-venv),
# made here if missing. Without network or pip it skips, saying why; under CI=true a skip is a
# failure.
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$(pwd)

fail() { echo "FAIL: deploy/zenoh: $*" >&2; exit 1; }
skip() {
  if [[ ${CI:-} == true ]]; then fail "$* (a skip is a failure under CI=true)"; fi
  echo "SKIP: deploy/zenoh: $*"
  exit 0
}

target=${CARGO_TARGET_DIR:-$repo/target}
explore=
for dir in "$target/release" "$target/debug"; do
  if [[ -x $dir/explore && -x $dir/explore-slam && ( -z $explore || $dir/explore -nt $explore ) ]]; then
    explore=$dir/explore
  fi
done
[[ -n $explore ]] || fail "no explore binary under $target (cargo build --bins first)"
command -v openssl >/dev/null || skip "openssl is not installed"

venv=${K8S_VALIDATE_VENV:-$target/k8s-validate-venv}
zenoh_version=$(awk '$0 == "name = \"zenoh\"" { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)
[[ -n $zenoh_version ]] || fail "no zenoh package in Cargo.lock"
if [[ ! -x $venv/bin/python ]]; then
  python3 -m venv "$venv" >/dev/null 2>&1 || skip "python3 -m venv failed (is python3-venv installed?)"
fi
if ! "$venv/bin/python" -c "import importlib.metadata as m, sys; sys.exit(m.version('eclipse-zenoh') != '$zenoh_version')" 2>/dev/null; then
  "$venv/bin/pip" install -q --disable-pip-version-check "eclipse-zenoh==$zenoh_version" ||
    skip "pip could not install eclipse-zenoh==$zenoh_version (the zenoh of Cargo.lock)"
fi

tmp=$(mktemp -d "${TMPDIR:-/tmp}/explore-zenoh-verify.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
bash deploy/zenoh/make-test-certs.sh "$tmp/tls" >/dev/null

"$venv/bin/python" - "$explore" "$tmp" <<'PY'
import json, pathlib, socket, subprocess, sys, time, zenoh
from importlib.metadata import version
explore, tmp = sys.argv[1], pathlib.Path(sys.argv[2])
tls = tmp / "tls"

with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
here = f"quic/127.0.0.1:{port}"
config = zenoh.Config.from_file(str(tls / "router.json5"))
config.insert_json5("listen/endpoints", json.dumps([here]))
router = zenoh.open(config)

def run(args, timeout):
    try:
        return subprocess.run([explore, *args], cwd=tmp, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        sys.exit(f"FAIL: deploy/zenoh: {' '.join(args[:3])} did not finish in {timeout} s")

def sha(out):
    return json.loads((tmp / out / "summary.json").read_text())["trajectory_sha256"]

try:
    trial = ["run", "--world", "cave", "--strategy", "closest", "--localization", "truth",
             "--sim-time-cap-s", "30", "--quiet"]
    ref = run([*trial, "--out", "inproc"], 120)
    if ref.returncode != 0:
        sys.exit(f"FAIL: deploy/zenoh: the in-process reference run:\n{ref.stderr[-2000:]}")
    watch = subprocess.Popen([explore, "watch", "--connect", here, "--zenoh-config", str(tls / "monitor.json5"),
                              "--timeout-s", "60", "secured"], cwd=tmp, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
    time.sleep(1)
    dep = run([*trial, "--out", "deployed", "--deploy", "processes", "--trial", "secured", "--connect", here,
               "--zenoh-config", str(tls / "launcher.json5"), "--node-zenoh-config", str(tls / "node.json5"),
               "--stall-timeout-s", "20"], 180)
    if dep.returncode != 0:
        sys.exit(f"FAIL: deploy/zenoh: the trial through the router:\n{dep.stderr[-3000:]}")
    if sha("deployed") != sha("inproc"):
        sys.exit(f"FAIL: deploy/zenoh: trajectory {sha('deployed')} through the router, {sha('inproc')} in-process")
    try:
        watched, _ = watch.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        watch.kill()
        sys.exit("FAIL: deploy/zenoh: explore watch as the monitor did not see the trial end")
    if watch.returncode != 0 or "finished" not in watched:
        sys.exit(f"FAIL: deploy/zenoh: explore watch as the monitor (status {watch.returncode}):\n{watched[-2000:]}")
    monitor = (tls / "monitor.json5").read_text()
    password = monitor.split('password: "')[1].split('"')[0]
    (tls / "wrong.json5").write_text(monitor.replace(password, "0" * 32))
    wrong = run(["watch", "--connect", here, "--zenoh-config", str(tls / "wrong.json5"), "--timeout-s", "10"], 60)
    if wrong.returncode == 0 or "cannot open the Zenoh session" not in wrong.stderr:
        sys.exit(f"FAIL: deploy/zenoh: a wrong password was not refused (status {wrong.returncode}):\n{wrong.stderr[-1000:]}")
finally:
    router.close()
print(f"zenohd's core (eclipse-zenoh {version('eclipse-zenoh')}) from router.json5: a trial as launcher and "
      f"nodes gave the in-process trajectory {sha('inproc')[:12]}, the monitor watched it, a wrong password was refused")
PY
echo "PASS: deploy/zenoh"

#!/usr/bin/env bash
# Validates deploy/k8s/*.yaml: (1) against the Kubernetes OpenAPI schemas, strictly (unknown
# fields are errors), for Kubernetes 1.33 (where backoffLimitPerIndex is GA) and the newest
# version the validator knows, with kubernetes-validate from PyPI installed into a virtualenv;
# the validator must also reject a deliberately broken Job, so a validator that checks nothing
# fails here. (2) against the project: every `explore` container's arguments parse with the
# built binary (`explore ARGS --help`), every experiment file named is the repo's
# config/experiments/ one (the image's /opt/explore/config), and the Indexed Job's completions
# equal that experiment's trial count. (3) The supervisor/worker/router topology of the
# manifests, run on loopback with a stand-in router (see below). No cluster runs here.
#
#   deploy/k8s/validate.sh         (EXPLORE=PATH picks the binary; default: the newer of
#                                   target/release/explore and target/debug/explore)
# The virtualenv lives in $K8S_VALIDATE_VENV (default target/k8s-validate-venv). Without network
# or pip it skips, saying why; under CI=true a skip is a failure.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
repo=$(pwd)
validator_version=1.37.0

skip() {
  if [[ ${CI:-} == true ]]; then echo "FAIL (a skip is a failure under CI=true): $*" >&2; exit 1; fi
  echo "SKIP: $*" >&2
  exit 0
}
fail() { echo "FAIL: $*" >&2; exit 1; }

target=${CARGO_TARGET_DIR:-$repo/target}
if [[ -z ${EXPLORE:-} ]]; then
  for candidate in "$target/release/explore" "$target/debug/explore"; do
    if [[ -x $candidate && ( -z ${EXPLORE:-} || $candidate -nt ${EXPLORE:-} ) ]]; then EXPLORE=$candidate; fi
  done
fi
[[ -n ${EXPLORE:-} && -x $EXPLORE ]] || fail "no explore binary: build it (cargo build --bins) or set EXPLORE=PATH"

venv=${K8S_VALIDATE_VENV:-$target/k8s-validate-venv}
if [[ ! -x $venv/bin/kubernetes-validate ]] ||
  [[ $("$venv/bin/kubernetes-validate" --version 2>/dev/null) != *"$validator_version"* ]]; then
  python3 -m venv "$venv" >/dev/null 2>&1 || skip "python3 -m venv failed (is python3-venv installed?)"
  "$venv/bin/pip" install -q --disable-pip-version-check "kubernetes-validate==$validator_version" ||
    skip "pip could not install kubernetes-validate==$validator_version"
fi
kv=$venv/bin/kubernetes-validate
manifests=(deploy/k8s/*.yaml)

# (1) The schemas.
for version in 1.33 1.37; do
  "$kv" --strict --quiet -k "$version" "${manifests[@]}" || fail "a manifest does not validate against Kubernetes $version"
  echo "schemas: ${#manifests[@]} files valid against Kubernetes $version (strict)"
done
broken=$(mktemp /tmp/explore-k8s-broken.XXXXXX.yaml)
trap 'rm -f "$broken"' EXIT
sed 's/completionMode: Indexed/completionMode: Indexd/; s/backoffLimitPerIndex:/backoffLimitPerIndx:/' \
  deploy/k8s/trials-job.yaml > "$broken"
if "$kv" --strict --quiet "$broken" >/dev/null 2>&1; then
  fail "the validator accepted a Job with a misspelt field and enum value: it checks nothing"
fi
echo "schemas: a misspelt Job is rejected, as it should be"

# (2) The manifests against the project.
"$venv/bin/python" - "$EXPLORE" "$repo" "${manifests[@]}" <<'PY'
import subprocess, sys, yaml, pathlib
explore, repo, files = sys.argv[1], pathlib.Path(sys.argv[2]), sys.argv[3:]
image_root = "/opt/explore/"
problems, checked = [], 0

def trial_count(path):
    out = subprocess.run([explore, "experiment", str(path), "--list"], capture_output=True, text=True)
    if out.returncode != 0:
        problems.append(f"{path}: {out.stderr.strip()}")
        return None
    return len(out.stdout.splitlines())

for f in files:
    for doc in yaml.safe_load_all(open(f)):
        if not doc or doc.get("kind") not in ("Job", "Deployment"):
            continue
        name = f"{f}: {doc['kind']}/{doc['metadata']['name']}"
        pod = doc["spec"]["template"]["spec"]
        for c in pod.get("initContainers", []) + pod["containers"]:
            if c.get("command") != ["explore"]:
                continue
            args = c.get("args", [])
            # $(VAR) is expanded by Kubernetes from the container's env; any value parses.
            run = subprocess.run([explore, *args, "--help"], capture_output=True, text=True)
            if run.returncode != 0:
                problems.append(f"{name} container {c['name']}: explore {' '.join(args)}: {run.stderr.strip()}")
            checked += 1
            for a in args:
                for value in {a, a.split("=", 1)[-1]}:
                    if value.startswith(image_root) and value.endswith(".toml"):
                        local = repo / value[len(image_root):]
                        if not local.is_file():
                            problems.append(f"{name}: {value} is not in the image (no {local})")
                        elif doc["kind"] == "Job" and doc["spec"].get("completionMode") == "Indexed":
                            n = trial_count(local)
                            if n is not None and doc["spec"].get("completions") != n:
                                problems.append(f"{name}: completions {doc['spec'].get('completions')}, but {local} has {n} trials")
if problems:
    print("\n".join("FAIL: " + p for p in problems), file=sys.stderr)
    sys.exit(1)
print(f"project: the arguments of {checked} explore containers parse, experiment files and completions match")
PY
# (3) The router topology, run: a Zenoh router of the zenoh version in Cargo.lock (Eclipse's
# Python binding, eclipse-zenoh from PyPI, opened in router mode: the same zenoh core as zenohd,
# standing in for the eclipse/zenoh image), the supervisor with supervisor-job.yaml's arguments
# and client configuration, and a worker with worker.yaml's arguments, on loopback, over a
# two-trial experiment; every trial must come back.
zenoh_version=$(awk '$0 == "name = \"zenoh\"" { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)
[[ -n $zenoh_version ]] || fail "no zenoh package in Cargo.lock"
if ! "$venv/bin/python" -c "import importlib.metadata as m, sys; sys.exit(m.version('eclipse-zenoh') != '$zenoh_version')" 2>/dev/null; then
  "$venv/bin/pip" install -q --disable-pip-version-check "eclipse-zenoh==$zenoh_version" ||
    skip "pip could not install eclipse-zenoh==$zenoh_version (the zenoh of Cargo.lock)"
fi
"$venv/bin/python" - "$EXPLORE" deploy/k8s/supervisor-job.yaml deploy/k8s/worker.yaml <<'PY'
import atexit, shutil, socket, subprocess, sys, tempfile, pathlib, yaml, zenoh
from importlib.metadata import version
explore, supervisor_file, worker_file = sys.argv[1:]

def container(path, kind):
    for doc in yaml.safe_load_all(open(path)):
        if doc and doc["kind"] == kind:
            return doc, doc["spec"]["template"]["spec"]["containers"][0]
    sys.exit(f"FAIL: no {kind} in {path}")

with socket.socket() as s:
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
here = f"tcp/127.0.0.1:{port}"
tmp = pathlib.Path(tempfile.mkdtemp(prefix="explore-k8s-topology."))
atexit.register(shutil.rmtree, tmp, ignore_errors=True)
(tmp / "tiny.toml").write_text('name = "tiny"\nworlds = ["cave"]\nstrategies = ["closest"]\nruns = 2\n'
                               'time_limit_s = 120.0\n[config.trial]\nsim_time_cap_s = 20.0\n')
client = next(d for d in yaml.safe_load_all(open(supervisor_file)) if d and d["kind"] == "ConfigMap")
(tmp / "client.json5").write_text(client["data"]["client.json5"].replace("tcp/zenoh-router:7447", here))
_, sup = container(supervisor_file, "Job")
_, wrk = container(worker_file, "Deployment")

def local(args):
    out = []
    for a in args:
        a = a.replace("tcp/zenoh-router:7447", here).replace("$(POD_NAME)", "worker-0")
        if a.endswith("quick.toml"):
            a = str(tmp / "tiny.toml")
        elif a.startswith("--zenoh-config="):
            a = f"--zenoh-config={tmp / 'client.json5'}"
        elif a == "--out=/scratch":
            a = f"--out={tmp / 'scratch'}"
        out.append(a)
    return out

s = w = None
router = zenoh.open(zenoh.Config.from_json5(
    f'{{mode: "router", listen: {{endpoints: ["{here}"]}}, scouting: {{multicast: {{enabled: false}}}}}}'))
try:
    s = subprocess.Popen([explore, *local(sup["args"]), "--no-report"], cwd=tmp, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    w = subprocess.Popen([explore, *local(wrk["args"])], cwd=tmp, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    try:
        sup_out, _ = s.communicate(timeout=240)
        wrk_out, _ = w.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        sys.exit("FAIL: the supervisor and worker did not finish a two-trial experiment in time")
finally:
    for p in (s, w):
        if p is not None and p.poll() is None:
            p.kill()
            p.wait()
    router.close()
results = (tmp / "runs/quick-workers/results.jsonl").read_text().splitlines() if s.returncode == 0 else []
if s.returncode != 0 or w.returncode != 0 or len(results) != 2 or not all('"status": "ok"' in r or '"status":"ok"' in r for r in results):
    print(f"FAIL: the supervisor (status {s.returncode}) and worker (status {w.returncode}) through a router:\n"
          f"--- supervisor\n{sup_out[-2000:]}\n--- worker\n{wrk_out[-2000:]}", file=sys.stderr)
    sys.exit(1)
print(f"topology: supervisor and worker with the manifests' arguments ran 2 trials through a zenoh {version('eclipse-zenoh')} router")
PY
echo "PASS: deploy/k8s"

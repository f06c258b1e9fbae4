#!/usr/bin/env bash
# Set everything up in ./.venv (first run: a few minutes; later runs: seconds), then run a job.
#
#   ./quickstart.sh main      the main job: hypermorl-demo, a ROS 2 preference sweep (see README)
#   ./quickstart.sh explorer  the preference explorer: steer a live hopper from a web page
#   ./quickstart.sh test      the whole test suite (as root it also installs Debian's chromium,
#                             chromedriver and stress-ng for the browser and load tests)
#   ./quickstart.sh shell     a shell with the environment set (for development)
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$PWD
VENV=$ROOT/.venv
JOB=${1:-main}
shift || true

python_for_venv() {
  for candidate in python3.11 python3 python; do
    if command -v "$candidate" >/dev/null 2>&1 &&
       "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] < (3, 11))'; then
      echo "$candidate"; return
    fi
  done
  echo "error: Python 3.11+ is needed" >&2; exit 1
}

setup_venv() {
  # Re-install only when the dependency declarations change.
  local stamp=$VENV/.hypermorl-installed want
  want=$(cat setup.py setup.cfg package.xml quickstart.sh constraints.txt | sha256sum | cut -c1-16)
  if [[ -f $stamp && $(cat "$stamp") == "$want" ]]; then return; fi
  echo "== setting up $VENV (log: $VENV/setup.log)"
  [[ -x $VENV/bin/python ]] || "$(python_for_venv)" -m venv "$VENV"
  local pip=("$VENV/bin/python" -m pip install --disable-pip-version-check)
  {
    "${pip[@]}" -U pip &&
    # torch first and pinned: an unpinned torch would pull a multi-GB CUDA build.
    "${pip[@]}" -c constraints.txt torch &&
    "${pip[@]}" -c constraints.txt -e ".[train,onnx,ros-pypi,explorer,ray,test,pgmorl]"
  } > "$VENV/setup.log" 2>&1 || { tail -30 "$VENV/setup.log" >&2; exit 1; }
  echo "$want" > "$stamp"
}

setup_test_tools() {
  # The browser tests drive Debian's chromium through its chromedriver (no browser download);
  # the load tests use stress-ng.  Without root the tests that need them skip and say why.
  command -v chromium >/dev/null && command -v chromedriver >/dev/null &&
    command -v stress-ng >/dev/null && return
  if [[ $(id -u) != 0 ]] || ! command -v apt-get >/dev/null; then
    echo "note: chromium, chromedriver or stress-ng missing (as root: apt-get install chromium" \
         "chromium-driver stress-ng); the tests that need them will skip" >&2
    return
  fi
  echo "== installing chromium, chromium-driver and stress-ng (log: $VENV/apt.log)"
  { apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      chromium chromium-driver stress-ng; } > "$VENV/apt.log" 2>&1 ||
    { tail -5 "$VENV/apt.log" >&2; echo "note: the install failed; those tests will skip" >&2; }
}

setup_venv
[[ $JOB == test ]] && setup_test_tools
# ROS 2 from PyPI: the venv is the ament prefix; DDS stays on loopback in a per-run domain.
export AMENT_PREFIX_PATH=$VENV
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( $$ % 101 + 1 ))}
unset RMW_IMPLEMENTATION
export PATH=$VENV/bin:$PATH

case $JOB in
  main)
    exec hypermorl-demo "$@" ;;
  explorer)
    exec hypermorl-explorer --real-time "$@" ;;
  test)
    # pytest exits 5 when it collects nothing: that is a failure here, not a pass.
    exec python -m pytest -q -p no:cacheprovider "$@" ;;
  shell)
    exec "${SHELL:-bash}" ;;
  *)
    echo "usage: $0 main|explorer|test|shell [args]" >&2; exit 2 ;;
esac

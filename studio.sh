#!/usr/bin/env bash
# NSM Studio set-up and launch. `./studio.sh` installs and opens the app;
# `./studio.sh test` installs and runs the whole test suite (under Xvfb when there is no display);
# `./studio.sh lint` installs and runs the import contracts, ruff and mypy.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"

PY=${PYTHON:-python3}
VENV=.venv
# Qt's xcb platform and VTK's OpenGL need these on a bare Debian/Ubuntu; Xvfb for headless tests.
X_LIBS="libxcb-icccm4 libxcb-keysyms1 libxcb-cursor0 libxkbcommon-x11-0 libegl1 libgl1 libgl1-mesa-dri libglu1-mesa libxrender1 libxi6 libsm6 libice6 libfontconfig1 libdbus-1-3"
HEADLESS_PKGS="xvfb xauth"

apt_install() {
  command -v apt-get >/dev/null 2>&1 || return 0
  local missing=()
  for p in "$@"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
  [ ${#missing[@]} -eq 0 ] && return 0
  local sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  echo "installing system packages: ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
}

setup_python() {
  [ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
  local stamp="$VENV/.setup-stamp" want
  want=$(cat pyproject.toml setup.py constraints.txt | sha256sum | cut -d' ' -f1)
  if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
    "$VENV/bin/python" -m pip install -q --upgrade pip
    # torch is pinned to 2.13.0 (a CPU build); installing it first keeps pip from pulling a CUDA one.
    "$VENV/bin/python" -m pip install -q -c constraints.txt "torch==2.13.0"
    # constraints.txt holds the exact versions we test with; pyproject.toml the ranges.
    "$VENV/bin/python" -m pip install -q -c constraints.txt -e ".[test]"
    echo "$want" > "$stamp"
  fi
}

case "${1:-run}" in
  test)
    shift || true
    apt_install $X_LIBS
    [ -n "${DISPLAY:-}" ] || apt_install $HEADLESS_PKGS
    setup_python
    # The Khronos glTF validator checks our GLB exports (tests skip it where npm is missing).
    if command -v npm >/dev/null 2>&1 && ! npm ls -g gltf-validator >/dev/null 2>&1; then
      npm install -g -s gltf-validator@2.0.0-dev.3.10 >/dev/null 2>&1 \
        || echo "note: could not install gltf-validator; its export checks will skip" >&2
    fi
    export PYVISTA_MULTI_SAMPLES=0
    set +e
    "$VENV/bin/python" -m pytest -m "not slow" "$@"
    rc=$?
    set -e
    # pytest exits 5 when it collected nothing: that is a failure, not a pass.
    [ $rc -eq 5 ] && echo "no tests were collected" >&2
    exit $rc
    ;;
  lint)
    # What CI checks before the tests: import contracts, ruff, mypy (config in pyproject.toml).
    shift || true
    setup_python
    rc=0
    "$VENV/bin/lint-imports" || rc=1
    "$VENV/bin/ruff" check . || rc=1
    "$VENV/bin/mypy" || rc=1
    exit $rc
    ;;
  run)
    shift || true
    apt_install $X_LIBS
    setup_python
    if [ -f main.py ] && "$VENV/bin/python" -c "import app" 2>/dev/null; then
      exec "$VENV/bin/python" main.py "$@"
    fi
    # Until the app lands: sample a garment and write its SVG.
    "$VENV/bin/nsm" pattern sample --type tee --n 1 --seed 0 --out demo
    echo "open demo/tee_0000.svg to see the sampled pattern"
    ;;
  *)
    echo "usage: ./studio.sh [run|test|lint] [args...]" >&2
    exit 2
    ;;
esac

#!/usr/bin/env bash
# A wheel of this checkout, installed in a fresh venv outside it, runs `nsm export` on the
# example garment it bundles: proof that assets/ ships as package data and nothing reads
# the checkout. Uses pip's cache, so after ./studio.sh it downloads nothing new.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PY=${PYTHON:-python3}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
.venv/bin/python -m pip wheel -q --no-deps --no-build-isolation -w "$tmp/dist" . >/dev/null
rm -rf build  # setuptools' scratch folder
"$PY" -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install -q -c constraints.txt "torch==2.13.0"
"$tmp/venv/bin/python" -m pip install -q -c constraints.txt "$tmp"/dist/nsm_studio-*.whl
cd "$tmp"  # nothing of the checkout on the path from here
example=$("$tmp/venv/bin/python" -c \
  "from nsm_core.assets import EXAMPLES_DIR; print(EXAMPLES_DIR / 'tee.json')")
case "$example" in "$tmp"/venv/*) ;; *) echo "example not from the wheel: $example" >&2; exit 1;; esac
"$tmp/venv/bin/nsm" export "$example" --out "$tmp/tee.glb"
"$tmp/venv/bin/nsm" export "$example" --out "$tmp/tee.obj"
test -s "$tmp/tee.glb" && test -s "$tmp/tee.obj"
echo "wheel check: nsm export from a clean venv wrote $(stat -c %s "$tmp/tee.glb") bytes of GLB"

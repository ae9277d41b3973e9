#!/usr/bin/env bash
# The README picture: the app editing a real garment, grabbed by `main.py --screenshot`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
run=(.venv/bin/python main.py --screenshot docs/studio.png --size 1600x960 "$@")
if [ -n "${DISPLAY:-}" ]; then "${run[@]}"; else xvfb-run -a -s "-screen 0 1920x1200x24" "${run[@]}"; fi

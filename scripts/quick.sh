#!/usr/bin/env bash
# The README's main job: install what is missing, build, run the default scene.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
for phi in 0.959 0.798 0.621 0.494; do ./build/app/interlock shape --sphericity "$phi"; done

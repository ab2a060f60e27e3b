#!/usr/bin/env bash
# The README's main job: install what is missing, build, run the short tapping scene
# data/scenes/quick.toml (200 grains, 10 taps; a few minutes on 2 cores) into out/quick.h5.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
mkdir -p out
./build/app/interlock run data/scenes/quick.toml -o out/quick.h5 --force "$@"

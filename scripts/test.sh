#!/usr/bin/env bash
# The README's test command: install what is missing, build with -Werror, run every test.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh -DINTERLOCK_WERROR=ON
cd build
ctest --output-on-failure -j"$(nproc)" --timeout 600

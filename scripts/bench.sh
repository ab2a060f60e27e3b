#!/usr/bin/env bash
# The benchmark (not a test): ms per step of both engines and of the peers YADE and LAMMPS on
# the stored dense packings, on 1 and 2 threads (LAMMPS: MPI ranks), measured in the same run,
# and their ratios; it rewrites docs/performance.md from the figures (validation/performance.py)
# and the hand-written history (validation/performance_notes.md). Stop other jobs first: the
# figures are of the machine as it is during the run.
#   bash scripts/bench.sh [STEPS]
set -euo pipefail
cd "$(dirname "$0")/.."
INTERLOCK_BENCH_DEPS=1 bash scripts/install-deps.sh
bash scripts/build.sh
steps="${1:-1000}"
out=out/bench
mkdir -p "$out"
machine="$(lscpu | sed -n 's/^Model name: *//p' | head -1), $(nproc) cores"
printf '{"bench": {"date": "%s", "commit": "%s", "machine": "%s"}}\n' "$(date -u '+%Y-%m-%d %H:%M UTC')" \
  "$(git rev-parse --short=12 HEAD 2>/dev/null || echo unknown)" "$machine" > "$out/results.jsonl"
for packing in data/packings/*.h5; do
  # Three rounds of the engines, each round every configuration: the VM's speed drifts by up to
  # 1.5x within minutes, and the median of alternated rounds keeps a ratio from catching a drift.
  for round in 1 2 3; do
    ./build/app/interlock bench "$packing" --steps "$steps" --json | tee -a "$out/results.jsonl"
  done
  for threads in 1 2; do
    yade -n -j "$threads" -x validation/peers/yade_bench.py "$packing" "$steps" 2>/dev/null | grep '^{' | tee -a "$out/results.jsonl"
    /usr/bin/python3 validation/peers/lammps_bench.py "$packing" "$steps" "$threads" --interlock build/app/interlock | tee -a "$out/results.jsonl"
  done
done
# LAMMPS multiplies its damping by the pair's effective mass: the conversion, checked by a
# head-on collision (its restitution must be the scene's, up to LAMMPS's explicit stepping).
/usr/bin/python3 validation/peers/lammps_bench.py data/packings/settled-phi0.798-n1000.h5 0 1 --check --interlock build/app/interlock | tee -a "$out/results.jsonl"
# Under load: each engine on 1 and 2 threads, and with the adaptive choice between them ("2a",
# integration.adaptive_threads, the default), while one competing process (`yes`) shares the
# cores. Fixed at 2 threads it is slower than on one; the adaptive choice must not be.
echo "# the engines under load (one competing process on the cores):"
yes > /dev/null &
competitor=$!
trap 'kill $competitor 2>/dev/null || true' EXIT
: > "$out/under-load.jsonl"
# Three rounds, the settings alternated within each: the medians are compared, and the spread
# of the one-thread rounds shows how far the VM's noise alone moves a figure.
for round in 1 2 3; do
  for packing in data/packings/*.h5; do
    ./build/app/interlock bench "$packing" --engines dem bullet --threads 1 2 --adaptive --steps "$steps" --json | grep '"engine"' | tee -a "$out/under-load.jsonl"
  done
done
kill "$competitor"
/usr/bin/python3 validation/performance.py "$out/results.jsonl" --load "$out/under-load.jsonl" \
  --markdown docs/performance.md --notes validation/performance_notes.md

#!/usr/bin/env bash
# The paper's long runs (validation/Snakefile, target `full`: 1000 grains x 500 taps per shape
# and seed) in the background, and their state. They outlive a session: stop them at any time,
# commit data/runs, and `start` resumes each from its file, here or on a fresh clone.
#
#   bash scripts/runs.sh start [RUN ...]   # resume or start in the background, niced, one thread
#                                          # each, two at a time; RUN (e.g. phi0.798-dem-seed2)
#                                          # goes first; log in out/full.log
#   bash scripts/runs.sh stop              # stop them: each keeps every completed tap
#   bash scripts/runs.sh status            # each run: taps done, at rest, steps, hours, rate, left
#   bash scripts/runs.sh binary            # build the campaign's engine; prints its path
#
# The runs use the campaign's engine, not the checkout's: the build of the commit named in
# data/runs/ENGINE (out/pinned/<commit>/interlock, built once from this clone's history), so
# that a run resumed after later commits changed the engines' arithmetic still equals the
# uninterrupted run bit for bit (data/runs/ENGINE says when that line may change).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
pin=$(sed -n '1s/^\([0-9a-f]\{40\}\)$/\1/p' data/runs/ENGINE)
[ -n "$pin" ] || { echo "runs.sh: data/runs/ENGINE:1: not a 40-digit commit hash" >&2; exit 2; }
bin=$root/out/pinned/$pin/interlock

# The campaign's engine, built in a worktree of the pinned commit (its own CMakeLists.txt, flags
# and sources; only the interlock target), then copied out and the worktree removed.
binary() {
  [ -x "$bin" ] && return 0
  git rev-parse --verify -q "$pin^{commit}" > /dev/null || {
    echo "runs.sh: data/runs/ENGINE names $pin, which this clone does not hold (a shallow clone? git fetch --unshallow)" >&2
    exit 2
  }
  local tree=$root/out/pinned/$pin/src
  rm -rf "$tree"
  git worktree prune
  git worktree add --detach --force "$tree" "$pin" > /dev/null
  echo "runs.sh: building the campaign's engine ($pin) in $tree" >&2
  cmake -S "$tree" -B "$tree/build" -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
  cmake --build "$tree/build" -j"$(nproc)" --target interlock > /dev/null
  install -m 755 "$tree/build/app/interlock" "$bin.new" && mv "$bin.new" "$bin"
  git worktree remove --force "$tree"
}

# The grid's runs only (their output is under data/runs): other jobs on the same binary, such as
# the sensitivity study's, are neither waited for nor stopped.
pattern="interlock run .*$root/data/runs/"
running() { pgrep -f "$pattern" > /dev/null; }

case "${1:-status}" in
start)
  shift
  INTERLOCK_VALIDATION_DEPS=1 bash scripts/install-deps.sh  # Snakemake, on a fresh machine
  if pgrep -f "snakemake -s validation/Snakefile" > /dev/null; then
    echo "runs.sh: the runs are already going (bash scripts/runs.sh stop first)" >&2
    exit 2
  fi
  binary
  rm -rf .snakemake/locks  # a stopped Snakemake leaves its lock; the run files hold their own
  first=()
  for run in "$@"; do
    [ -f "data/runs/$run.h5" ] || [[ "$run" =~ ^phi0\.[0-9]+-(dem|bullet)-seed[0-9]+$ ]] || {
      echo "runs.sh: $run is not a run of the grid (phiX-ENGINE-seedN, data/runs)" >&2
      exit 2
    }
    first+=("$root/out/reproduction/$run.done")
  done
  nohup snakemake -s validation/Snakefile --cores 2 --rerun-incomplete --keep-going \
    ${first[@]+--prioritize "${first[@]}"} -- ${first[@]+"${first[@]}"} full \
    >> out/full.log 2>&1 &
  echo "runs.sh: started (Snakemake pid $!); progress: bash scripts/runs.sh status, log out/full.log"
  ;;
stop)
  pkill -TERM -f "snakemake -s validation/Snakefile" || true
  sleep 2
  pkill -TERM -f "$pattern" || true  # each run finishes writing and exits (docs/output.md)
  for _ in $(seq 60); do
    running || pgrep -f "snakemake -s validation/Snakefile" > /dev/null || break
    sleep 1
  done
  if running; then echo "runs.sh: a run is still writing after 60 s" >&2; exit 1; fi
  rm -rf .snakemake/locks
  echo "runs.sh: stopped; commit data/runs to keep their progress"
  ;;
status)
  /usr/bin/python3 validation/runfile.py status data/runs/*.h5
  ;;
binary)
  INTERLOCK_VALIDATION_DEPS=1 bash scripts/install-deps.sh > /dev/null
  binary
  echo "$bin"
  ;;
*)
  echo "usage: bash scripts/runs.sh start [RUN ...] | stop | status | binary" >&2
  exit 2
  ;;
esac

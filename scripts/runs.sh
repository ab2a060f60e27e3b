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
#
# The runs use a copy of the binary (out/bin/interlock), so that a rebuild never changes the
# program under a running job; when no run is going, `start` builds the checkout and copies its
# binary there (a run resumed by another build continues with the same bits only if the
# engine's arithmetic is unchanged: docs/output.md).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
bin=$root/out/bin/interlock

# The grid's runs only (their output is under data/runs): other jobs on the same binary, such as
# the sensitivity study's, are neither waited for nor stopped.
pattern="$bin run .*$root/data/runs/"
running() { pgrep -f "$pattern" > /dev/null; }

case "${1:-status}" in
start)
  shift
  INTERLOCK_VALIDATION_DEPS=1 bash scripts/install-deps.sh  # Snakemake, on a fresh machine
  if pgrep -f "snakemake -s validation/Snakefile" > /dev/null; then
    echo "runs.sh: the runs are already going (bash scripts/runs.sh stop first)" >&2
    exit 2
  fi
  if ! running; then
    bash scripts/build.sh  # up to date: a second or two
    mkdir -p out/bin
    install -m 755 build/app/interlock "$bin.new" && mv "$bin.new" "$bin"
  fi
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
    --config interlock="$bin" ${first[@]+--prioritize "${first[@]}"} -- ${first[@]+"${first[@]}"} full \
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
*)
  echo "usage: bash scripts/runs.sh start [RUN ...] | stop | status" >&2
  exit 2
  ;;
esac

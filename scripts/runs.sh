#!/usr/bin/env bash
# The paper's long runs (validation/Snakefile, target `full`: 1000 grains x 500 taps per shape
# and seed) in the background, and their state. They outlive a session: stop them at any time,
# commit data/runs, and `start` resumes each from its file, here or on a fresh clone.
#
#   bash scripts/runs.sh start [--only] [RUN ...]  # resume or start in the background, niced,
#                                          # one thread each, two at a time; the first two RUNs
#                                          # (e.g. phi0.798-dem-seed2) go first; with --only, only
#                                          # the RUNs (a core freed is left to the next campaign
#                                          # in the order); log in out/full.log
#   bash scripts/runs.sh stop              # stop them: each keeps every completed tap
#   bash scripts/runs.sh status            # each run: taps done, at rest, steps, hours, rate, left
#   bash scripts/runs.sh binary [COMMIT]   # build the campaign's engine (or COMMIT's); prints its path
#   bash scripts/runs.sh dynamics [--cores N]  # the relaxation study's runs (validation/dynamics.py,
#                                          # data/dynamics) in the background, below the grid's
#                                          # priority; log in out/dynamics.log
#   bash scripts/runs.sh lammps [--cores N]    # the LAMMPS comparison in the background, in its
#                                          # order: the step study (validation/lammps_step.py),
#                                          # Snakemake lammps_codes, then the settling restart
#                                          # test (validation/settling.py --all: every state, its
#                                          # control, its tap replicas); below the grid's
#                                          # priority; log in out/lammps.log
#   bash scripts/runs.sh sensitivity [ARG ...]  # the sensitivity study's missing runs in the
#                                          # background (validation/sensitivity.py --jobs 1 ARG ...,
#                                          # niced like the grid); log in out/sensitivity.log
#   bash scripts/runs.sh three-codes [--cores N] [RUN ...]  # the three-code comparison's
#                                          # missing runs in the background, N at a time (default
#                                          # 1), below the others' priority; RUN (e.g.
#                                          # fill-phi0.494-yade-seed1) goes first; log in
#                                          # out/three-codes.log
#
# `stop` stops all of them (and validation/friction_cost.py's and validation/facets.py's runs) and
# parks the sensitivity study's unfinished runs in data/sensitivity/unfinished/, the settling
# test's stopped YADE relaxations in data/settling/unfinished/ and the facet test's in
# data/settling/facets/unfinished/ (commit them: a new machine resumes them); a stopped
# three-code run resumes only on this machine (its files stay in out/), so start those early in
# a session; the LAMMPS step study's and friction-cost runs are in data/ (commit
# them), the settling and lammps_codes runs in out/.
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

# The grid's runs only (their output is under data/runs); the side studies' runs, on the same
# binary, have patterns of their own below (`start` neither waits for nor stops them).
pattern="interlock run .*$root/data/runs/"
running() { pgrep -f "$pattern" > /dev/null; }
# The side studies: the sensitivity driver and its runs (out/sensitivity), the three-code runs
# (out/validation/three-codes: interlock's and YADE's; their Snakemake stops with the grid's).
side_drivers="validation/sensitivity.py --study sensitivity|validation/lammps_step.py|validation/settling.py|validation/facets.py|runs.sh lammps-chain|validation/friction_cost.py"
side_runs="interlock run .*$root/out/sensitivity/|$root/out/validation/three-codes/|interlock run .*$root/data/dynamics/|validation/peers/lammps_run.py|lmp -in in.interlock|yade_run.py .*$root/out/settling/|interlock run .*$root/(data/lammps|data/friction|out/settling|out/validation/lammps-codes)/"

# The three-code runs Snakemake would still run, from its dry run (the list lives in the Snakefile).
three_missing() {
  snakemake -s validation/Snakefile -n --nolock three_codes three_codes_rest 2>/dev/null |
    sed -n 's|^ *output: .*/three-codes/\(.*\)\.json$|\1|p' | sort
}

case "${1:-status}" in
start)
  shift
  only=0
  if [ "${1:-}" = "--only" ]; then only=1; shift; [ $# -gt 0 ] || { echo "runs.sh: start --only needs the RUNs to run" >&2; exit 2; }; fi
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
  # Snakemake 7.21 starts every prioritized job at once, whatever --cores says (four named runs
  # ran four at a time on two cores): only the first two are prioritized, the rest follow.
  if [ $only = 1 ]; then
    targets=("${first[@]}")
    first=()  # nothing else runs, so nothing to put first
  else
    targets=(${first[@]+"${first[@]}"} full)
    [ ${#first[@]} -le 2 ] || first=("${first[@]:0:2}")
  fi
  nohup snakemake -s validation/Snakefile --cores 2 --rerun-incomplete --keep-going \
    ${first[@]+--prioritize "${first[@]}"} -- "${targets[@]}" \
    >> out/full.log 2>&1 &
  echo "runs.sh: started (Snakemake pid $!); progress: bash scripts/runs.sh status, log out/full.log"
  ;;
stop)
  pkill -TERM -f "$side_drivers" || true  # no new side run starts
  pkill -TERM -f "snakemake -s validation/Snakefile" || true
  sleep 2
  pkill -TERM -f "$pattern" || true  # each run finishes writing and exits (docs/output.md)
  pkill -TERM -f "$side_runs" || true
  for _ in $(seq 60); do
    running || pgrep -f "$side_runs" > /dev/null || pgrep -f "snakemake -s validation/Snakefile" > /dev/null || break
    sleep 1
  done
  if running || pgrep -f "$side_runs" > /dev/null; then echo "runs.sh: a run is still writing after 60 s" >&2; exit 1; fi
  rm -rf .snakemake/locks
  /usr/bin/python3 validation/sensitivity.py --study sensitivity --park
  /usr/bin/python3 validation/settling.py --park  # YADE's stopped relaxations, into data/settling/unfinished
  /usr/bin/python3 validation/facets.py --park  # and the facet test's, into data/settling/facets/unfinished
  echo "runs.sh: stopped; commit data/runs to keep their progress"
  ;;
status)
  /usr/bin/python3 validation/runfile.py status data/runs/*.h5
  echo
  /usr/bin/python3 validation/sensitivity.py --study sensitivity --status
  echo
  missing=$(three_missing)
  present=$(ls data/validation/three-codes/*.json 2> /dev/null | wc -l)
  echo "three codes: $present of $((present + $(echo -n "$missing" | grep -c .))) runs summarised"
  waiting=0
  for run in $missing; do
    f=out/validation/three-codes/$run.h5
    if pgrep -f "$f" > /dev/null; then
      # interlock's runs: taps done from the file; YADE's: the last line of its log
      if [ -f "$f.part.lock" ]; then where=$(/usr/bin/python3 validation/runfile.py status "$f.part" | tail -1 | awk '{print ($2 == "fill") ? "in the fill" : $2 " taps"}')
      else where=$(tail -1 "$f.log" 2> /dev/null | sed 's/^ *//' | cut -c1-90); fi
      echo "  $run: running, $where"
    elif ls "$f"* > /dev/null 2>&1; then echo "  $run: stopped (resumes on this machine)"
    else waiting=$((waiting + 1)); fi
  done
  [ "$waiting" -eq 0 ] || echo "  $waiting not begun"
  echo
  echo "LAMMPS comparison: step study $(ls data/lammps/step-*.h5 2> /dev/null | wc -l) of 9 runs$( [ -f data/lammps/step.toml ] && echo ", step chosen: t_c/$(sed -n 's/^fraction = //p' data/lammps/step.toml)" ), lammps_codes $(ls data/validation/lammps-codes/*.json 2> /dev/null | wc -l) of 55 summaries; the settling test:"
  /usr/bin/python3 validation/settling.py --status
  echo
  echo "relaxation study (data/dynamics): $(/usr/bin/python3 validation/dynamics.py --runs | wc -l) runs not complete"
  ls data/dynamics/*.h5 > /dev/null 2>&1 && /usr/bin/python3 validation/runfile.py status data/dynamics/*.h5
  ;;
lammps)
  shift
  cores=1
  if [ "${1:-}" = "--cores" ]; then cores=${2:-}; shift 2 || shift; fi
  [[ "$cores" =~ ^[1-9][0-9]*$ ]] || { echo "runs.sh: lammps --cores takes a positive whole number, not '$cores'" >&2; exit 2; }
  INTERLOCK_VALIDATION_DEPS=1 bash scripts/install-deps.sh  # Snakemake and LAMMPS, on a fresh machine
  if pgrep -f "runs.sh lammps-chain|validation/lammps_step.py|validation/settling.py|snakemake .*lammps_codes" > /dev/null; then
    echo "runs.sh: the LAMMPS comparison is already going (bash scripts/runs.sh stop first)" >&2
    exit 2
  fi
  binary
  [ -x build/app/interlock ] || { echo "runs.sh: the LAMMPS comparison exports with this checkout's build: bash scripts/build.sh first" >&2; exit 2; }
  # The order of the issue: the step first (its verdict, data/lammps/step.toml, is the
  # comparison's step), then the comparison's runs (what its acceptance counts), then the settling
  # test (every state, its control and tap replicas); each part skips what is done.
  # On two or more cores the 100-tap LAMMPS run (about 6 h of a core, resumable by chunks) takes
  # one core from the start and the rest goes on the others; the report when both lanes end.
  # Below the grid's priority (the long runs' order: Bullet's protocol first).
  snake="snakemake -s validation/Snakefile --rerun-incomplete --keep-going"
  step="/usr/bin/python3 validation/lammps_step.py --jobs \$1"
  settle="/usr/bin/python3 validation/settling.py --all --jobs \$1"
  if [ "$cores" -ge 2 ]; then
    lanes="$snake --cores 1 lammps_codes_long & $step && $snake --cores \$1 lammps_codes_short && $settle; wait; $snake --cores \$0 lammps_codes"
  else
    lanes="$step && $snake --cores \$0 lammps_codes && $settle"
  fi
  nohup nice -n 9 bash -c "exec -a 'runs.sh lammps-chain' bash -c \"$lanes\" \"\$0\" \"\$1\"" "$cores" "$((cores > 1 ? cores - 1 : 1))" \
    >> out/lammps.log 2>&1 &
  echo "runs.sh: LAMMPS comparison started (pid $!); progress: bash scripts/runs.sh status, log out/lammps.log"
  ;;
sensitivity)
  shift
  if pgrep -f "$side_drivers" > /dev/null; then
    echo "runs.sh: the sensitivity study is already going (bash scripts/runs.sh stop first)" >&2
    exit 2
  fi
  binary
  nohup /usr/bin/python3 validation/sensitivity.py --study sensitivity --jobs 1 "$@" >> out/sensitivity.log 2>&1 &
  echo "runs.sh: sensitivity study started (pid $!); progress: bash scripts/runs.sh status, log out/sensitivity.log"
  ;;
three-codes)
  shift
  cores=1
  if [ "${1:-}" = "--cores" ]; then cores=${2:-}; shift 2 || shift; fi
  [[ "$cores" =~ ^[1-9][0-9]*$ ]] || { echo "runs.sh: three-codes --cores takes a positive whole number, not '$cores'" >&2; exit 2; }
  INTERLOCK_VALIDATION_DEPS=1 INTERLOCK_BENCH_DEPS=1 bash scripts/install-deps.sh  # Snakemake, YADE
  first=()
  if [ $# -gt 0 ]; then missing=$(three_missing); fi
  for run in "$@"; do
    [ -f "data/validation/three-codes/$run.json" ] || grep -qx -- "$run" <<< "$missing" || {
      echo "runs.sh: $run is not a missing run of the three-code comparison (KIND-phiX-CODE-seedN, e.g." \
        "fill-phi0.494-yade-seed1; the list is THREE in validation/Snakefile, bash scripts/runs.sh status)" >&2
      exit 2
    }
    first+=("$root/data/validation/three-codes/$run.json")
  done
  if pgrep -f "three_codes|$root/out/validation/three-codes/" > /dev/null; then
    echo "runs.sh: the three-code runs are already going (bash scripts/runs.sh stop first)" >&2
    exit 2
  fi
  binary
  # Niced once more than the grid and the sensitivity runs (the rule's own nice on top): they
  # take what those leave.
  nohup nice -n 9 snakemake -s validation/Snakefile --cores "$cores" --rerun-incomplete --keep-going \
    ${first[@]+--prioritize "${first[@]}"} -- ${first[@]+"${first[@]}"} three_codes three_codes_rest \
    >> out/three-codes.log 2>&1 &
  echo "runs.sh: three-code runs started (Snakemake pid $!); progress: bash scripts/runs.sh status, log out/three-codes.log"
  ;;
dynamics)
  shift
  cores=1
  if [ "${1:-}" = "--cores" ]; then cores=${2:-}; shift 2 || shift; fi
  [[ "$cores" =~ ^[1-9][0-9]*$ ]] || { echo "runs.sh: dynamics --cores takes a positive whole number, not '$cores'" >&2; exit 2; }
  INTERLOCK_VALIDATION_DEPS=1 bash scripts/install-deps.sh  # Snakemake, on a fresh machine
  if pgrep -f "snakemake .*dynamics" > /dev/null; then
    echo "runs.sh: the relaxation study is already going (bash scripts/runs.sh stop first)" >&2
    exit 2
  fi
  binary
  # The study's order (dynamics.ORDER: phi = 0.494 strict first): its next two runs go first
  # (Snakemake's --prioritize, two at most: see `start`).
  first=()
  while read -r criterion phi seed _; do
    first+=("$root/out/dynamics/phi$phi-$criterion-seed$seed.done")
  done < <(/usr/bin/python3 validation/dynamics.py --runs | head -2)
  # Below the grid's priority (the long runs' order: Bullet's protocol, LAMMPS, then this).
  nohup nice -n 9 snakemake -s validation/Snakefile --cores "$cores" --rerun-incomplete --keep-going \
    ${first[@]+--prioritize "${first[@]}"} -- ${first[@]+"${first[@]}"} dynamics \
    >> out/dynamics.log 2>&1 &
  echo "runs.sh: relaxation study started (Snakemake pid $!); progress: bash scripts/runs.sh status, log out/dynamics.log"
  ;;
binary)
  INTERLOCK_VALIDATION_DEPS=1 bash scripts/install-deps.sh > /dev/null
  if [ -n "${2:-}" ]; then  # another commit's build, the same way (scripts/same_bits.sh)
    pin=$(git rev-parse --verify -q "$2^{commit}") || { echo "runs.sh: binary: '$2' is not a commit of this clone" >&2; exit 2; }
    bin=$root/out/pinned/$pin/interlock
  fi
  binary
  echo "$bin"
  ;;
*)
  echo "usage: bash scripts/runs.sh start [RUN ...] | sensitivity [ARG ...] | three-codes [--cores N] [RUN ...] | dynamics [--cores N] | lammps [--cores N] | stop | status | binary" >&2
  exit 2
  ;;
esac

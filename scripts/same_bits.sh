#!/usr/bin/env bash
# Does this checkout's build give the same bits as another build? The check behind every "same
# bits" claim (an optimisation, a refactor) and behind a change of data/runs/ENGINE.
#
#   bash scripts/same_bits.sh [--against COMMIT] [--ours BINARY] [--run RUN.h5 ...]
#
# Runs with ./build/app/interlock (or BINARY, e.g. the build of a worktree with one change
# undone) and with COMMIT's build (default HEAD: the working tree against
# the last commit; `bash scripts/runs.sh binary COMMIT` builds it once, out/pinned/<commit>/):
# a fill + 2 taps of 200 grains (tests/scenes/short-tapping.toml) with the DEM, with Bullet on one
# thread and with Bullet on two; and each RUN (a committed run file) continued by one tap, both
# builds from the same copy (a complete run extended by --taps, one in progress resumed up to its
# next rest state). Every dataset and attribute is compared (h5diff), the builds' version and the
# wall-clock columns aside, and objects only ours adds. Exit 0: the same bits; 1: they differ (what
# differs is printed).
set -euo pipefail
cd "$(dirname "$0")/.."
against=HEAD
ours=$PWD/build/app/interlock
runs=()
while [ $# -gt 0 ]; do
  case "$1" in
    --against) against=${2:?--against needs a commit}; shift 2 ;;
    --ours) ours=$(realpath "${2:?--ours needs a binary}"); shift 2 ;;
    --run) runs+=("${2:?--run needs a run file}"); shift 2 ;;
    *) echo "same_bits.sh: unknown argument '$1' (--against COMMIT, --ours BINARY, --run RUN.h5)" >&2; exit 2 ;;
  esac
done
command -v h5diff > /dev/null || { echo "same_bits.sh: needs h5diff (apt-get install hdf5-tools)" >&2; exit 2; }
[ -x "$ours" ] || { echo "same_bits.sh: $ours: no such build (bash scripts/build.sh builds this checkout's)" >&2; exit 2; }
theirs=$(bash scripts/runs.sh binary "$against" | tail -1)
work=$(mktemp -d /tmp/same-bits.XXXXXX)
trap 'rm -rf "$work"' EXIT

# Objects in one file only, and objects whose contents differ, but for what a build may change
# without changing the physics. An object only in ours (a new observable's dataset) is an
# addition, printed but not a difference: every object of theirs must be ours, with its bits.
differences() {
  # h5diff -v's object table: an "x" in column 5 if the first file has it, in column 12 if the second does.
  h5diff -v "$1" "$2" 2>&1 | awk '/^ +x +(x +)?\// {a = substr($0, 5, 1) == "x"; b = substr($0, 12, 1) == "x"
      if (a && !b) print "  only in the first: " $NF; if (b && !a) print "  only in the second: " $NF}' | sort -u || true
  h5diff -r "$1" "$2" 2>&1 | awk '/^(dataset|attribute):/{obj=$0} /differences found/{ if ($1 != "0") print "  " $1 " in " obj }' |
    grep -v "version of\|resumes of\|wall_seconds\|run_seconds" || true
}
status=0
compare() {  # label, file a, file b
  local found added
  found=$(differences "$2" "$3")
  added=$(grep "only in the first" <<< "$found" | sed 's/only in the first/added by ours/' || true)
  found=$(grep -v "only in the first" <<< "$found" || true)
  if [ -n "$found" ]; then echo "$1: DIFFERENT"; echo "$found"; status=1; else echo "$1: the same bits"; fi
  [ -z "$added" ] || echo "$added"
}
scene=tests/scenes/short-tapping.toml
for setting in "dem 1" "bullet 1" "bullet 2"; do
  set -- $setting
  for side in ours theirs; do
    binary=$ours; [ "$side" = theirs ] && binary=$theirs
    nice "$binary" run "$scene" --engine "$1" --taps 2 --set fill.count=200 --set integration.threads="$2" \
      --set integration.adaptive_threads=false -o "$work/$1-$2-$side.h5" --no-progress > /dev/null
  done
  compare "fill + 2 taps, $1 on $2 thread(s)" "$work/$1-$2-ours.h5" "$work/$1-$2-theirs.h5"
done
for run in ${runs[@]+"${runs[@]}"}; do
  name=$(basename "$run" .h5)
  taps=$(/usr/bin/python3 -c "import h5py,sys; f=h5py.File(sys.argv[1]); t=f['taps/eta'].shape[0]-1; print(t, int(f.attrs['complete']))" "$run")
  set -- $taps
  for side in ours theirs; do
    binary=$ours; [ "$side" = theirs ] && binary=$theirs
    cp "$run" "$work/$name-$side.h5"
    if [ "$2" = 1 ]; then
      nice "$binary" run --resume -o "$work/$name-$side.h5" --taps $(($1 + 1)) --no-progress > /dev/null
    else
      # In progress: resumed until its next rest state, then stopped (SIGINT keeps every rest state).
      nice "$binary" run --resume -o "$work/$name-$side.h5" --no-progress > /dev/null 2>&1 &
      pid=$!
      until [ "$(/usr/bin/python3 -c "import h5py,sys; print(h5py.File(sys.argv[1])['taps/eta'].shape[0]-1)" "$work/$name-$side.h5" 2> /dev/null)" = $(($1 + 1)) ]; do sleep 2; done
      kill -INT "$pid"; wait "$pid" || true
    fi
  done
  if [ "$2" = 1 ]; then
    compare "$name extended by one tap" "$work/$name-ours.h5" "$work/$name-theirs.h5"
  else  # stopped at different moments: the rest states are compared, not the checkpoints
    found=$(differences "$work/$name-ours.h5" "$work/$name-theirs.h5" | grep -v "checkpoint\|last_good\|only in the first" || true)
    if [ -n "$found" ]; then echo "$name resumed one tap: DIFFERENT"; echo "$found"; status=1
    else echo "$name resumed one tap: the same bits (rest states; the checkpoints are where each was stopped)"; fi
  fi
done
exit $status

#!/usr/bin/env bash
# What one robot does per tick in a real run, counted rather than timed (so the same on a busy
# machine): instructions, and the distinct cache lines and pages of code and data it touches,
# by mapping and by function. The robot runs under valgrind's lackey (SWARM_WRAP_ROBOT), the
# rest of the swarm as usual; scripts/footprint.c reads the trace.
#
#   scripts/robot-footprint.sh [ROBOTS [TICKS [ROBOT [WARM_UP]]]]   (default 100 300 7 100)
#
# Needs valgrind and gcc. The trace takes about 1.2 MB per tick on disk, in a temp directory
# removed at the end. A run of ROBOTS robots for TICKS ticks; the first WARM_UP ticks (start-up,
# first plans) are left out.
set -euo pipefail
robots=${1:-100}
ticks=${2:-300}
robot=${3:-7}
warm_up=${4:-100}
cd "$(dirname "$0")/.."
cargo build --release -p orchestrator
bin=$PWD/target/release/orchestrator
work=$(mktemp -d)
# FOOTPRINT_KEEP=DIR keeps the trace, the maps and the symbols there for a closer look.
trap 'if [ -n "${FOOTPRINT_KEEP:-}" ]; then mkdir -p "$FOOTPRINT_KEEP" && cp "$work"/{trace,maps,symbols} "$FOOTPRINT_KEEP"/; fi; rm -rf "$work"' EXIT
gcc -O2 -o "$work/footprint" scripts/footprint.c
nm -C "$bin" > "$work/symbols"
# A robot's tick: from one wake-up to the next (robot-proc's `Hosted::on_wake`, never inlined).
boundary=$(awk '$3 == "robot_proc::process::Hosted::on_wake" { print $1; exit }' "$work/symbols")
[ -n "$boundary" ] || { echo "robot-footprint.sh: no Hosted::on_wake in $bin" >&2; exit 1; }
SWARM_WRAP_ROBOT="$robot valgrind --tool=lackey --trace-mem=yes --log-file=$work/trace" \
  "$bin" run --robots "$robots" --ticks "$ticks" --startup-timeout-s 300 \
  --tick-timeout-ms 60000 --out "$work/run" > "$work/log" 2>&1 &
run=$!
# The robot's mappings once its ports exist: while the clock runs.
until grep -q 'the clock starts' "$work/log"; do
  kill -0 "$run" 2> /dev/null || { cat "$work/log" >&2; exit 1; }
  sleep 0.2
done
pid=$(pgrep -f -- "valgrind.* robot --id $robot " | head -1)
cat "/proc/$pid/maps" > "$work/maps"
wait "$run" || { cat "$work/log" >&2; exit 1; }
base=$(awk -v exe="$bin" '$6 == exe { split($1, r, "-"); print r[1]; exit }' "$work/maps")
echo "robot $robot of $robots, ticks $warm_up..$ticks ($(grep -o 'in [0-9.]* s: [0-9]* ticks/s' "$work/log"))"
"$work/footprint" "$work/maps" "$work/symbols" "$base" "$boundary" "$warm_up" < "$work/trace"

#!/usr/bin/env bash
# Regenerates orchestrator/hot-code.txt: the functions robot processes run in their tick loop,
# hottest first, from a CPU profile of a 1000-robot run. orchestrator/build.rs hands the list to
# the linker (lld's --symbol-ordering-file), which lays those functions out next to each other:
# a robot's tick then runs on a few pages of code instead of pages all over the 22 MiB binary,
# and at 1000 processes every page is a TLB miss after each context switch.
#
# Needs `perf` (Debian's linux-perf) and root or perf_event_paranoid <= 0. Symbols missing from
# a later build (renamed functions) are skipped by the linker; rerun this after large changes.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p orchestrator
bin=target/release/orchestrator
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$bin" run --robots 1000 --ticks 800 --quiet --out "$work/run" > /dev/null &
run=$!
# Past the start-up (about 4 s for 1000 robots): profile the tick loop only.
sleep 8
perf record -a -F 1999 -o "$work/perf.data" -- sleep 6 2>/dev/null
wait "$run"
# Robots' functions first (hottest first), then the other processes' (the orchestrator, the
# Analyzer, the planner run the same binary).
perf report -i "$work/perf.data" --no-children --sort comm,dso,sym --no-demangle -g none \
    --stdio 2>/dev/null |
  awk '$3 == "orchestrator" && $4 == "[.]" {
         sub("%", "", $1); g = ($2 ~ /^robot-/) ? "robot" : "other"; w[g, $5] += $1
       }
       END { for (k in w) { split(k, p, SUBSEP); print p[1], w[k], p[2] } }' |
  sort -k1,1r -k2,2gr | awk '!seen[$3]++ { print $3 }' > "$work/hot-code.txt"
lines=$(wc -l < "$work/hot-code.txt")
if [ "$lines" -lt 50 ]; then
  echo "hot-code.sh: only $lines robot functions in the profile; orchestrator/hot-code.txt kept" >&2
  exit 1
fi
mv "$work/hot-code.txt" orchestrator/hot-code.txt
echo "orchestrator/hot-code.txt: $lines functions"

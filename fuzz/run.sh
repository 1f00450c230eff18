#!/usr/bin/env bash
# Runs every fuzz target (or the ones named) for SECONDS each with libFuzzer, on the stable
# toolchain: the build uses the coverage flags of `cargo fuzz build --sanitizer none`
# (cargo-fuzz 0.13), so cargo-fuzz itself need not be installed. New inputs go to
# fuzz/target/corpus/<target> (seeded from fuzz/seeds/<target>), crashes to
# fuzz/artifacts/<target>/. Prints one line per target: executions, corpus, crashes.
# Exit status 1 if any target crashed.
#
#   fuzz/run.sh 30                 # every target, 30 s each
#   fuzz/run.sh 600 scenario       # one target, 10 minutes
set -euo pipefail
cd "$(dirname "$0")"

seconds=${1:?usage: fuzz/run.sh SECONDS [TARGET...]}
shift
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(scenario instance_json instance_wta bus_messages link_messages)

triple=$(rustc -vV | sed -n 's/^host: //p')
# Instrument only the code of the target (not build scripts or proc macros: hence --target).
export RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing -Cdebug-assertions"
# Not --locked: fuzz/Cargo.lock follows the workspace's dependencies, which move with every
# crate that lands; a stale lock must not fail the CI (refresh it with `cargo metadata`).
nice -n 10 cargo build --release --target "$triple" --bins

failed=0
printf '%-14s %12s %8s %8s\n' target executions corpus crashes
for t in "${targets[@]}"; do
  corpus=target/corpus/$t
  artifacts=artifacts/$t
  mkdir -p "$corpus" "$artifacts"
  log=target/fuzz-$t.log
  status=0
  # -rss_limit_mb: an input that makes the parser hold 2 GiB is a crash too.
  "target/$triple/release/$t" "$corpus" "seeds/$t" -max_total_time="$seconds" \
    -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$artifacts/" >"$log" 2>&1 \
    || status=$?
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  crashes=$(find "$artifacts" -type f | wc -l)
  printf '%-14s %12s %8s %8s\n' "$t" "${execs:-?}" "$(ls "$corpus" | wc -l)" "$crashes"
  if [ "$status" -ne 0 ] || [ "$crashes" -gt 0 ]; then
    failed=1
    echo "fuzz target $t failed (exit $status); log: fuzz/$log" >&2
    grep -m5 -E 'panicked|ERROR|SUMMARY' "$log" >&2 || true
  fi
done
exit "$failed"

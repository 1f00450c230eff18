#!/usr/bin/env bash
# The README's table of bad inputs: runs the release binaries on each and prints a Markdown
# row per input with the exit status and the first line of the error. Nothing is spawned for
# any of them (each is refused before), so it takes seconds.
#
#   cargo build --release && fuzz/bad_inputs.sh > /tmp/table.md
set -uo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
orch=$root/target/release/orchestrator
planner=$root/target/release/planner-proc
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export TMPDIR=$work RUST_LOG=warn
small=$root/scenarios/small.toml

row() { # description, then the command
  local what=$1
  shift
  local err status
  err=$("$@" 2>&1 >/dev/null </dev/null)
  status=$?
  err=$(printf '%s\n' "$err" | grep -v '^\s*$' | grep -v '^For more information' | grep -v '^Usage:' | head -1)
  err=${err//$work/…}
  err=${err//$root/…}
  err=${err//|/\\|}
  printf '| %s | %s | %s |\n' "$what" "$status" "$err"
}

edit() { # sed expression → path of the edited copy of small.toml
  local path=$work/bad.toml
  sed "$1" "$small" >"$path"
  echo "$path"
}

run() { "$orch" run --quiet --out "$work/out" "$@"; }

echo '| bad input | exit | what it gets (first line of stderr) |'
echo '|---|---|---|'
# Each: what the README shows :: the sed expression that makes it from small.toml.
while IFS= read -r line; do
  [ -n "$line" ] || continue
  row "scenario: \`${line%% :: *}\`" run --scenario "$(edit "${line#* :: }")"
done <<'CASES'
dt = 1e20 :: s/^dt = 0.5/dt = 1e20/
dt = 1e39 :: s/^dt = 0.5/dt = 1e39/
dt = 1e-50 :: s/^dt = 0.5/dt = 1e-50/
dt = 0.0 :: s/^dt = 0.5/dt = 0.0/
dt = nan :: s/^dt = 0.5/dt = nan/
dt = inf :: s/^dt = 0.5/dt = inf/
ticks = 0 :: s/^ticks = 300/ticks = 0/
ticks = 2000000 :: s/^ticks = 300/ticks = 2000000/
ticks = 99999999999999999999 :: s/^ticks = 300/ticks = 99999999999999999999/
speed = 1e39 :: 0,/speed = 1.2/s//speed = 1e39/
radius = 1e-45 :: 0,/radius = 0.4/s//radius = 1e-45/
radius = 30.0 :: 0,/radius = 0.4/s//radius = 30.0/
battery = 0.0 :: 0,/battery = 300.0/s//battery = 0.0/
battery = 1e7 :: 0,/battery = 300.0/s//battery = 1e7/
sensor_range = -1.0 :: 0,/sensor_range = 25.0/s//sensor_range = -1.0/
drain_per_metre = 1e-300 :: 0,/drain_per_metre = 1.0/s//drain_per_metre = 1e-300/
width = height = 20000 (--robots 1 in the issue) :: s/^width = 50.0/width = 20000.0/; s/^height = 40.0/height = 20000.0/
width = height = 2000 :: s/^width = 50.0/width = 2000.0/; s/^height = 40.0/height = 2000.0/
width = -5.0 :: s/^width = 50.0/width = -5.0/
height = 1e300 :: s/^height = 40.0/height = 1e300/
danger = 0.0 :: 0,/danger = /s/danger = [0-9.]*/danger = 0.0/
crews = 0 :: 0,/crews = /s/crews = [0-9]*/crews = 0/
crews = 4000000000 :: 0,/crews = /s/crews = [0-9]*/crews = 4000000000/
growth = 2.0 :: 0,/growth = /s/growth = [0-9.]*/growth = 2.0/
arrival_rate = 1.0 over 1000000 ticks :: 0,/growth = /s/growth = [0-9.]*/&\narrival_rate = 1.0/; s/^ticks = 300/ticks = 1000000/
step = 0.0 :: 0,/step = /s/step = [0-9.]*/step = 0.0/
epoch_ticks = 0 :: s/^epoch_ticks = .*/epoch_ticks = 0/
robots.count = -4 :: s/^count = 20/count = -4/
name = "../etc" :: s|^name = "small"|name = "../etc"|
[arena] colour = "red" :: s/^\[arena\]/[arena]\ncolour = "red"/
height =  (no value) :: s/^height = 40.0/height = /
CASES
: >"$work/empty.toml"
printf '\xff\xfe' >"$work/binary.toml"
head -c 2000000 /dev/zero | tr '\0' '#' >"$work/huge.toml"
mkfifo "$work/fifo.toml"
mkdir -p "$work/dir.toml"
row 'scenario: `/dev/zero`' run --scenario /dev/zero
row 'scenario: a FIFO' run --scenario "$work/fifo.toml"
row 'scenario: a directory' run --scenario "$work/dir.toml"
row 'scenario: 2 MB of comments' run --scenario "$work/huge.toml"
row 'scenario: empty file' run --scenario "$work/empty.toml"
row 'scenario: not UTF-8' run --scenario "$work/binary.toml"
row 'scenario: missing file' run --scenario "$work/missing.toml"
row '`--robots 2049`' run --scenario "$small" --robots 2049
row '`--robots 16385`' run --scenario "$small" --robots 16385
a1000=$(edit 's/^width = 50.0/width = 1000.0/; s/^height = 40.0/height = 1000.0/')
row '`--robots 2000` on a 1000 m × 1000 m arena' run --scenario "$a1000" --robots 2000
row '`--ticks 4294967295`' run --scenario "$small" --ticks 4294967295
row '`--startup-timeout-s 18446744073709551615`' run --scenario "$small" --startup-timeout-s 18446744073709551615
row '`--tick-timeout-ms 0`' run --scenario "$small" --tick-timeout-ms 0
row '`--restart-backoff-ms 1000000000`' run --scenario "$small" --restart-backoff-ms 1000000000
row '`--max-restarts 5000`' run --scenario "$small" --max-restarts 5000
row '`--planner-iterations 0`' run --scenario "$small" --planner-iterations 0
row '`--chaos 1.5`' run --scenario "$small" --chaos 1.5
row '`--chaos NaN`' run --scenario "$small" --chaos NaN
row '`--chaos 0.3 --chaos-window 10..5`' run --scenario "$small" --chaos 0.3 --chaos-window 10..5
row '`--chaos-window 5..10` without `--chaos`' run --scenario "$small" --chaos-window 5..10
row '`--comm-range 0`' run --scenario "$small" --comm-range 0
row '`--comm-range 1e7`' run --scenario "$small" --comm-range 1e7
row '`--planner cbba --kill analyzer@5`' run --scenario "$small" --planner cbba --kill analyzer@5
row '`--kill robot:1@5000` on a 50-tick run' run --scenario "$small" --ticks 50 --kill robot:1@5000
row '`--kill robot:99@5` (20 robots)' run --scenario "$small" --kill robot:99@5
row '`--kill robot:1@x`' run --scenario "$small" --kill robot:1@x
row '`--kill analyzer@5:HUP`' run --scenario "$small" --kill analyzer@5:HUP
row '`--kill orchestrator@5:STOP`' run --scenario "$small" --kill orchestrator@5:STOP
row '`--kill robot:1@5 --kill robot:1@9`' run --scenario "$small" --kill robot:1@5 --kill robot:1@9
row '`--resume robot:1@5` (never stopped)' run --scenario "$small" --resume robot:1@5
row '`--corrupt problem@5 --planner nearest`' run --scenario "$small" --corrupt problem@5 --planner nearest
row '`--corrupt report@300` (300 ticks)' run --scenario "$small" --corrupt report@300
touch "$work/afile"
row '`--out` naming an existing file' "$orch" run --quiet --scenario "$small" --out "$work/afile"
row '`--out` below a file' "$orch" run --quiet --scenario "$small" --out "$work/afile/sub"
row '`compare --seeds 0`' "$orch" compare --scenario "$small" --seeds 0 --out "$work/c"
row '`compare --policies fips,bogus`' "$orch" compare --scenario "$small" --policies fips,bogus --out "$work/c"
row '`bench-faults --json DIR`' "$orch" bench-faults --quick --scenario "$small" --json "$work" --out "$work/bf"
row '`bench-bus --json DIR`' "$orch" bench-bus --quick --json "$work"
row '`bench-bus --peers 100000`' "$orch" bench-bus --quick --peers 100000
row '`bench-bus --payloads 12`' "$orch" bench-bus --quick --payloads 12
row '`bench-bus --samples 0`' "$orch" bench-bus --quick --samples 0
echo s3cret >"$work/secret"
remote() { run --scenario "$small" --robots 20 --listen tcp/127.0.0.1:7 --remote b:5 --secret-file "$work/secret" "$@"; }
row '`--listen 127.0.0.1:7447`' run --scenario "$small" --listen 127.0.0.1:7447 --remote b:5 --secret-file "$work/secret"
row '`--remote b/c:5`' run --scenario "$small" --listen tcp/127.0.0.1:7 --remote b/c:5 --secret-file "$work/secret"
row '`--remote b:0`' run --scenario "$small" --listen tcp/127.0.0.1:7 --remote b:0 --secret-file "$work/secret"
row '`--remote b:30` (20 robots)' run --scenario "$small" --robots 20 --listen tcp/127.0.0.1:7 --remote b:30 --secret-file "$work/secret"
row '`--remote b:5 --remote b:5`' remote --remote b:5
row '`--secret-file /dev/zero`' run --scenario "$small" --listen tcp/127.0.0.1:7 --remote b:5 --secret-file /dev/zero
row '`--kill robot:17@5` (robot on host `b`)' remote --kill robot:17@5
row '`--remote b:5` without `--listen`' run --scenario "$small" --remote b:5
row '`host --connect udp/127.0.0.1:7447`' "$orch" host --connect udp/127.0.0.1:7447 --name b --secret-file "$work/secret" --once
row '`host --name "a b"`' "$orch" host --connect tcp/127.0.0.1:7 --name "a b" --secret-file "$work/secret" --once
row '`host --startup-timeout-s 0`' "$orch" host --connect tcp/127.0.0.1:7 --name b --secret-file "$work/secret" --startup-timeout-s 0
row '`--record DIR`' "$orch" run --quiet --scenario "$small" --out "$work/r" --record "$work"
row '`--live localhost` (no port)' "$orch" run --quiet --scenario "$small" --out "$work/r" --live localhost
row '`--kill recorder@5` without `--record`' "$orch" run --quiet --scenario "$small" --out "$work/r" --kill recorder@5
row '`bench-record --pairs 0`' "$orch" bench-record --scenario "$small" --pairs 0 --out "$work/br"
row '`bench-record --json DIR`' "$orch" bench-record --scenario "$small" --json "$work" --out "$work/br"
row '`replay FILE` without `--check` or `--planner`' "$orch" replay "$work/afile"
row '`replay /dev/zero --check`' "$orch" replay /dev/zero --check
row '`replay` of a missing file' "$orch" replay "$work/missing.mcap" --check
row '`replay` of a file that is no MCAP' "$orch" replay "$small" --check
printf '1 100 16777216\n' >"$work/w1.txt"
for i in $(seq 100); do echo 1; done >>"$work/w1.txt"
printf '0 1000000000000 1\n' >"$work/w2.txt"
printf '1 1 0\n5\n0 0 0.5\n' >"$work/w3.txt"
printf '2 1 1\n5\n0 0 0.5\n0 0 0.5\n' >"$work/w4.txt"
python3 -c "print('{\"weights\": [' + ','.join(['1']*10**6) + '], \"p\": [' + ','.join(['[]']*10**6) + ']}')" >"$work/j1.json"
printf '{"weights": [1], "p": [[NaN]]}' >"$work/j2.json"
head -c 17000000 /dev/zero | tr '\0' ' ' >"$work/j3.json"
row 'planner: WTA header `1 100 16777216`' "$planner" solve --instance "$work/w1.txt"
row 'planner: WTA header `0 1000000000000 1`' "$planner" solve --instance "$work/w2.txt"
row 'planner: WTA `mu = 0`' "$planner" solve --instance "$work/w3.txt"
row 'planner: WTA pair given twice' "$planner" solve --instance "$work/w4.txt"
row 'planner: JSON, 10⁶ weights, 10⁶ empty rows' "$planner" solve --instance "$work/j1.json"
row 'planner: JSON with NaN' "$planner" solve --instance "$work/j2.json"
row 'planner: 17 MB instance' "$planner" solve --instance "$work/j3.json"
row 'planner: `/dev/zero`' "$planner" solve --instance /dev/zero
row 'planner: `--time-limit-ms 18446744073709551615`' "$planner" solve --instance "$work/j2.json" --time-limit-ms 18446744073709551615
row 'planner: `bench --json DIR`' "$planner" bench --json "$work"

#!/bin/sh
# Two hosts on one machine, measured side by side: the all-local run against the same run
# with half the swarm on a second "host" (the agent in its own mount namespace with private
# /dev/shm and /tmp, joined over Zenoh on loopback TCP), in alternating pairs; then the
# detection time of a lost host (its agent SIGKILLed mid-run).
#
#   scripts/bench-hosts.sh [PAIRS] [KILLS]      (root; after `cargo build --release`)
#
# Prints one line per run and a summary; the runs' outputs stay in $OUT (default
# runs/bench-hosts). Extra `run` options go in $RUN_ARGS (default: the paper's experiment).
set -eu
PAIRS=${1:-3}
KILLS=${2:-3}
ORCH=${ORCH:-$(pwd)/target/release/orchestrator}
OUT=${OUT:-runs/bench-hosts}
RUN_ARGS=${RUN_ARGS:-}
REMOTE=${REMOTE:-50}
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
SECRET="$OUT/secret"
umask 077
head -c 24 /dev/urandom | od -An -tx1 | tr -d ' \n' > "$SECRET"
umask 022

port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }

# host NAME ENDPOINT LOG: the agent in its own mount namespace (backgrounded; its pid goes to
# LOG.pid: the namespace's own /tmp hides the caller's)
host() {
    HOST_SECRET_FILE="$SECRET" ORCH="$ORCH" unshare -m sh -c '
        s=$(cat "$HOST_SECRET_FILE"); mount -t tmpfs tmpfs /dev/shm; mount -t tmpfs tmpfs /tmp
        umask 077; printf "%s\n" "$s" > /tmp/secret; export TMPDIR=/tmp
        "$ORCH" host --connect "$1" --name "$2" --once --secret-file /tmp/secret &
        echo $!; wait $!' host "$2" "$1" 2> "$3" > "$3.pid" &
}

p50() { python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); print("%.3f" % r["tick_ms"]["p50"])' "$1"; }

i=1
while [ "$i" -le "$PAIRS" ]; do
    "$ORCH" run $RUN_ARGS --quiet --out "$OUT/local-$i" > /dev/null
    ep="tcp/127.0.0.1:$(port)"
    RUST_LOG=warn "$ORCH" run $RUN_ARGS --quiet --out "$OUT/split-$i" --listen "$ep" \
        --remote "b:$REMOTE" --secret-file "$SECRET" > /dev/null 2> "$OUT/split-$i.log" &
    orch=$!
    host b "$ep" "$OUT/split-$i.host.log"
    wait "$orch"
    wait
    same=$(cmp -s "$OUT/local-$i/timeline.csv" "$OUT/split-$i/timeline.csv" && echo identical || echo DIFFERENT)
    l=$(p50 "$OUT/local-$i/report.json"); s=$(p50 "$OUT/split-$i/report.json")
    lat=$(python3 -c 'import json,sys; h=json.load(open(sys.argv[1]))["hosts"][0]; print("%.3f/%.3f" % (h["frame_latency_ms"]["p50"], h["frame_latency_ms"]["p99"]))' "$OUT/split-$i/report.json")
    echo "pair $i: tick p50 local $l ms, split $s ms ($(python3 -c "print('%.2f' % ($s/$l))")x), frame latency to host p50/p99 $lat ms, timelines $same"
    i=$((i + 1))
done

k=1
while [ "$k" -le "$KILLS" ]; do
    ep="tcp/127.0.0.1:$(port)"
    RUST_LOG=warn,orchestrator=info "$ORCH" run $RUN_ARGS --quiet --out "$OUT/kill-$k" --listen "$ep" \
        --remote "b:$REMOTE" --secret-file "$SECRET" > /dev/null 2> "$OUT/kill-$k.log" &
    orch=$!
    host b "$ep" "$OUT/kill-$k.host.log"
    until grep -q "the clock starts" "$OUT/kill-$k.log" 2>/dev/null; do sleep 0.05; done
    until [ -s "$OUT/kill-$k.host.log.pid" ]; do sleep 0.05; done
    sleep 1
    killed_at=$(date -u +%s.%N)
    kill -KILL "$(cat "$OUT/kill-$k.host.log.pid")"
    wait "$orch"
    wait
    python3 - "$OUT/kill-$k" "$killed_at" <<'PY'
import json, re, sys, datetime
out, killed = sys.argv[1], float(sys.argv[2])
r = json.load(open(out + "/report.json"))
f = [x for x in r["faults"] if x["target"].startswith("host:")][0]
seen = None
for line in open(out + ".log"):
    if "host lost" in line and "lockstep" in line:
        t = re.sub(r"\x1b\[[0-9;]*m", "", line).split()[0]
        seen = datetime.datetime.fromisoformat(t.replace("Z", "+00:00")).timestamp()
        break
print("kill %s: SIGKILL -> lockstep knows %.1f ms (report detect_ms, last heard -> known: %.1f ms), goals_lost %d, ticks %d"
      % (out.rsplit("-", 1)[1], (seen - killed) * 1e3 if seen else float("nan"), f["detect_ms"], r["goals_lost"], r["ticks"]))
PY
    k=$((k + 1))
done

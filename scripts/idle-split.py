#!/usr/bin/env python3
"""Where a lockstep run leaves a CPU idle: for every idle stretch of one CPU, what the other
CPUs ran meanwhile. A CPU-bound tick has no idle time to give away, so idle time in a
run whose robots queue for the CPUs is the part of the tick that runs on one CPU only (the
orchestrator's steps between the last report and the next frame, the planner's solve that the
tick waits for) or robots left queued on one CPU while another idles.

    perf sched record -o sched.data -- sleep 1      # during a run, past its start-up
    perf sched timehist -i sched.data > timehist.txt
    scripts/idle-split.py timehist.txt [TICKS_PER_S]

Prints each CPU's share of time by kind of task, then the idle time of a CPU split by what the
others ran (robots, or each other process by pid), per second of trace and, given the run's
ticks/s, per tick. Robot processes are the tasks named `robot-<id>`.
"""

import bisect
import collections
import re
import sys

LINE = re.compile(r"\s*([\d.]+)\s+\[(\d+)\]\s+(\S+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)")


def runs_by_cpu(path):
    """Each CPU's runs as (start, end, kind, task), from `perf sched timehist`'s lines (a
    line is a run that ended at its time and lasted its run time)."""
    runs = collections.defaultdict(list)
    for line in open(path):
        m = LINE.match(line)
        if not m:
            continue
        end, cpu, task, run_ms = float(m.group(1)), int(m.group(2)), m.group(3), float(m.group(6))
        kind = "idle" if task == "<idle>" else "robot" if task.startswith("robot-") else task
        runs[cpu].append((end - run_ms / 1000, end, kind, task))
    return runs


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    runs = runs_by_cpu(sys.argv[1])
    per_tick = float(sys.argv[2]) if len(sys.argv) == 3 else None
    if len(runs) < 2:
        sys.exit("idle-split.py: fewer than two CPUs in the trace")
    t0 = max(r[0][0] for r in runs.values())
    t1 = min(r[-1][1] for r in runs.values())
    span = t1 - t0
    unit = f"ms per tick at {per_tick:g} ticks/s" if per_tick else "ms per second"
    scale = 1000 / (span * per_tick) if per_tick else 1000 / span
    print(f"trace {span:.3f} s")
    for cpu, rs in sorted(runs.items()):
        share = collections.Counter()
        for a, b, kind, _ in rs:
            a, b = max(a, t0), min(b, t1)
            if b > a:
                share["robots" if kind == "robot" else kind] += b - a
        top = ", ".join(f"{k} {v / span * 100:.1f} %" for k, v in share.most_common(4))
        print(f"cpu {cpu}: {top}")
    meanwhile = collections.Counter()
    for cpu, rs in runs.items():
        others = [(c, o, [r[0] for r in o]) for c, o in runs.items() if c != cpu]
        for a, b, kind, _ in rs:
            a, b = max(a, t0), min(b, t1)
            if kind != "idle" or b <= a:
                continue
            for _, o, starts in others:
                i = max(bisect.bisect_right(starts, a) - 1, 0)
                while i < len(o) and o[i][0] < b:
                    oa, ob, okind, otask = o[i]
                    overlap = min(b, ob) - max(a, oa)
                    if overlap > 0 and okind != "idle":
                        meanwhile["robots" if okind == "robot" else otask] += overlap
                    i += 1
    print(f"a CPU idle while another runs ({unit}):")
    for task, t in meanwhile.most_common(8):
        print(f"  {task:24s} {t * scale:.2f}")


if __name__ == "__main__":
    main()

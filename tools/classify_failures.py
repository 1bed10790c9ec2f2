#!/usr/bin/env python3
"""Classify the failed episodes of a `sera bench table1` run by re-running each with `sera run`
and reading its trace and state machine.

Usage: python3 tools/classify_failures.py TABLE1_DIR --model M --graph G [--sera-graph G6]
           [--method sera] [--perception sensors] [--without X,Y] [--sera BIN] [--behaviours scripted,random]

Prints one line per failed episode and a count per class. Classes:
  collision/<fault>/<heard|unheard>/<state at contact>
  timeout/blocked-goal  — arm_1 standing for the last 5 s, arm_2 within 0.3 rad of its goal
                          for most of them (the goal inside what the arm believes arm_1 may occupy)
  timeout/boxed-in      — mostly held (stopped, planning) for the last 5 s away from the goal
  timeout/oscillation   — over 20 state transitions in the last 5 s, little progress
  timeout/slow          — still moving at the end, progress made (needs more time)
Standard library only.
"""
import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile


def mjc(a, b):
    return max(abs(x - y) for x, y in zip(a, b))


def classify(ep, res):
    r = res["result"]
    if r["outcome"] == "collision":
        c = r["contact"]
        last = r["trace"][-1]["telemetry"].get("state") if r["trace"] else None
        heard = "heard" if c.get("heard_before") else "unheard"
        return f"collision/{c['fault']}/{heard}/{last}", f"{c['a']['name']}-{c['b']['name']} at {c['t_s']:.2f} s"
    trace = r["trace"]
    t_end = r["execution_s"]
    goal = res["scenario"]["arm2_targets"][r["targets_reached"]][1]
    last = [row for row in trace if row["t"] >= t_end - 5.0]
    arm1_still = all(mjc(row["q1"], last[0]["q1"]) < 1e-6 for row in last)
    near = sum(mjc(row["q2"], goal) < 0.3 for row in last) / max(1, len(last))
    states = [s for s in r.get("states", []) if s[0] >= t_end - 5.0]
    held = sum(row["telemetry"].get("state") in ("stopped", "planning", "waiting") for row in last) / max(1, len(last))
    moved = sum(mjc(a["q2"], b["q2"]) for a, b in zip(last, last[1:]))
    progress = mjc(last[0]["q2"], goal) - mjc(last[-1]["q2"], goal)
    detail = f"target {r['targets_reached']}, near goal {near:.0%}, held {held:.0%}, {len(states)} transitions, moved {moved:.2f} rad, arm_1 {'still' if arm1_still else 'moving'}"
    if arm1_still and near > 0.5:
        return "timeout/blocked-goal", detail
    if len(states) > 20 and progress < 0.1:
        return "timeout/oscillation", detail
    if held > 0.5:
        return "timeout/boxed-in", detail
    if progress > 0.05:
        return "timeout/slow", detail
    return "timeout/oscillation", detail


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("table1")
    ap.add_argument("--model", required=True)
    ap.add_argument("--graph", required=True)
    ap.add_argument("--sera-graph")
    ap.add_argument("--method", default="sera")
    ap.add_argument("--perception", default="sensors")
    ap.add_argument("--without", default="")
    ap.add_argument("--sera", default="target/release/sera")
    ap.add_argument("--behaviours", default="scripted,random")
    a = ap.parse_args()
    doc = json.load(open(os.path.join(a.table1, "table1.json")))
    keep = set(a.behaviours.split(","))
    fails = [e for e in doc["episodes"]
             if e["method"] == a.method and e["outcome"] != "success" and e["behaviour"] in keep]
    counts = collections.Counter()
    with tempfile.TemporaryDirectory() as tmp:
        for e in fails:
            out = os.path.join(tmp, f"{e['mode']}-{e['behaviour']}-{e['seed']}")
            cmd = [a.sera, "run", "--model", a.model, "--graph", a.graph, "--method", a.method,
                   "--mode", e["mode"].lower(), "--behaviour", e["behaviour"], "--seed", str(e["seed"]),
                   "--episodes", "1", "--threads", "1", "--no-certify", "--plots", "0", "--out", out,
                   "--time-limit", str(doc["time_limit_s"]), "--perception", a.perception]
            if a.sera_graph:
                cmd += ["--sera-graph", a.sera_graph]
            if a.without:
                cmd += ["--without", a.without]
            subprocess.run(cmd, check=True, capture_output=True)
            res = json.load(open(os.path.join(out, f"episode_{e['seed']}.json")))
            if res["result"]["outcome"] != e["outcome"]:
                # Another build, or the table's run differed: nothing to classify.
                print(f"  (seed {e['seed']}: {res['result']['outcome']} when re-run, {e['outcome']} in the table; not classified)")
                counts["not reproduced"] += 1
                continue
            cls, detail = classify(e, res)
            counts[cls] += 1
            print(f"{e['mode']} {e['behaviour']:9} {e['seed']:5}  {cls:45} {detail}")
    print()
    for k, v in sorted(counts.items()):
        print(f"{v:4}  {k}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

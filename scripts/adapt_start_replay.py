#!/usr/bin/env python3
"""Replay the predictive controller's start aim, margin and switch-to-cheap-work rules offline (issue 15).

Reads the logged predictive runs (the published 0e46be4 block's four and session 10's dev runs, data/dev/predict/S10-*,
`*-frames.csv` with their JSON) that were planned with the
session-9/10 margin (median + 1.7 robust deviations of the last 40 measured / predicted ratios,
0.85 T until 10 ratios are known, the first 4 frames not counted) and asks, to first order, what
another rule would have given. As in adapt_margin_replay.py, a frame's ratio r = m / p is taken as
independent of the rule; a frame the logged plan put at its aim (p >= 0.97 x the aim the logged
rule had then) is planned at the new aim instead (p' = p x new / old, m' = r x p'); a frame held
below the aim by the damping or the evidence keeps p unless the new aim is lower. Transfer-function
switch frames keep their logged times, except, with --drop, the frames whose work at the last knobs
fell by more than 1.5x (dense runs only: their rays follow from the resolution): those are planned
at the new aim / drop margin with their logged ratio (the logged ratio was taken at the held,
coarser step: a first-order guess, which the paired runs check).

No GPU, no timing: the numbers do not depend on the machine's load.

  scripts/adapt_start_replay.py [--data DIR] [--json OUT]
"""
import csv, glob, json, math, os, sys
from adapt_common import pct, replay_arguments, write_json_atomic

SETUP = 2.0


def load_runs(root):
    out = []
    pats = ["adapt-mandelbulb-frames.csv", "adapt-highfreq-frames.csv", "adapt-mri-frames.csv",
            "adapt-mandelbulb-foveated-frames.csv", "dev/predict/S10-*-frames.csv"]
    files = sorted(set(f for p in pats for f in glob.glob(os.path.join(root, p))))
    for f in files:
        j = f.replace("-frames.csv", ".json")
        try:
            doc = json.load(open(j))
            rows = [r for r in csv.DictReader(open(f)) if r["mode"] == "predictive"]
        except (OSError, KeyError, ValueError) as e:
            print(f"{f}: skipped ({e})", file=sys.stderr)
            continue
        # Only runs planned with the current margin and the primed start under SCHED_FIFO.
        if not rows or doc.get("scheduling", {}).get("policy") != "SCHED_FIFO" or not doc.get("primed", True):
            continue
        if float(doc.get("drop_margin", 1.0) or 1.0) > 1.0 or doc.get("evidence", "work") != "work":
            continue
        if any(k in doc for k in ("start_aim", "margin_learning_frames")) and (
                doc.get("start_aim", 0.85) != 0.85 or doc.get("margin_learning_frames", 4) != 4):
            continue
        T = float(doc["target_ms"])
        fov = "foveated" in f
        drop = [False] * len(rows)
        for i in range(1, len(rows)):
            a, b = rows[i - 1], rows[i]
            if fov:
                continue
            sa, sb = float(a["step_factor"]), float(b["step_factor"])
            ra = float(a["resolution_scale"])
            # The CSV's samples per ray are at the frame's own step: back to step 1, then at the last step.
            s1a, s1b = float(a["estimated_samples_per_ray"]) * sa, float(b["estimated_samples_per_ray"]) * sb
            wl = ra * ra * (s1a / sa + float(a["estimated_jumps_per_ray"]) + SETUP)
            wn = ra * ra * (s1b / sa + float(b["estimated_jumps_per_ray"]) + SETUP)
            drop[i] = wn < wl / 1.5
        out.append(dict(file=os.path.relpath(f, root), T=T, seq=seq_of(f),
                        m=[float(r["frame_ms"]) for r in rows], p=[float(r["predicted_ms"]) for r in rows],
                        tf=[r["tf_change"] == "1" for r in rows], drop=drop))
    return out


def seq_of(f):
    for s in ("foveated", "highfreq", "mri", "mandelbulb"):
        if s in os.path.basename(f):
            return s
    return "?"


def aim_rule(start, n_min, z, window, cap=1.0):
    def aim(logs):
        if len(logs) < n_min:
            return start
        L = logs[-window:]
        m = pct(L, 50)
        sd = 1.4826 * pct([abs(x - m) for x in L], 50)
        return min(cap, max(0.6, math.exp(-(m + z * sd))))
    return aim


LOGGED = dict(start=0.85, n_min=10, z=1.7, window=40, learn=4)


def replay(r, rule, drop_margin=None):
    T, m, p = r["T"], r["m"], r["p"]
    old = aim_rule(LOGGED["start"], LOGGED["n_min"], LOGGED["z"], LOGGED["window"])
    new = aim_rule(rule["start"], rule["n_min"], rule["z"], rule["window"], rule.get("cap", 1.0))
    logs_old, logs_new, out = [], [], []
    for i in range(len(m)):
        a, a2 = old(logs_old) * T, new(logs_new) * T
        ratio = m[i] / p[i] if p[i] > 0 else 1.0
        if r["drop"][i] and drop_margin:
            mi = ratio * a2 / drop_margin
        elif r["tf"][i] or p[i] <= 0:
            mi = m[i]
        elif p[i] >= 0.97 * a:
            mi = ratio * p[i] * a2 / a
        else:
            mi = ratio * min(p[i], a2)
        out.append(mi)
        if p[i] > 0 and not r["tf"][i]:
            if i >= LOGGED["learn"]:
                logs_old.append(math.log(ratio))
            if i >= rule["learn"]:
                logs_new.append(math.log(ratio))
    return out


def score(R, rule, drop_margin=None):
    per = []
    for r in R:
        out = replay(r, rule, drop_margin)
        T = r["T"]
        per.append(dict(file=r["file"], seq=r["seq"],
                        rmse=100 * math.sqrt(sum((x - T) ** 2 for x in out) / len(out)) / T,
                        over=100 * sum(x > T for x in out) / len(out),
                        max_over=100 * max(0.0, max(out) - T) / T))
    return per


def summary(per):
    res = {}
    for s in ("mandelbulb", "highfreq", "mri", "foveated"):
        P = [x for x in per if x["seq"] == s]
        if P:
            res[s] = dict(runs=len(P), rmse_median=pct([x["rmse"] for x in P], 50),
                          rmse_le_10=sum(x["rmse"] <= 10 for x in P), over_median=pct([x["over"] for x in P], 50),
                          over_le_5=sum(x["over"] <= 5 for x in P), max_over=max(x["max_over"] for x in P))
    return res


def main():
    a = replay_arguments(__doc__)
    R = load_runs(a.data)
    if not R:
        sys.exit(f"adapt_start_replay: no predictive runs under {a.data}")
    rules = []
    rules.append((dict(LOGGED), None))
    for start in (0.9, 0.92, 0.94):
        for z in (1.7, 1.85, 2.0):
            for cap in (1.0, 0.95, 0.94, 0.93):
                for dm in (None, 1.1):
                    rules.append((dict(start=start, n_min=10, z=z, window=40, learn=4, cap=cap), dm))
    print(f"{len(R)} runs: " + ", ".join(f"{s} {sum(r['seq'] == s for r in R)}" for s in ("mandelbulb", "highfreq", "mri", "foveated")))
    print(f"{'start':>5s} {'n_min':>5s} {'learn':>5s} {'z':>4s} {'cap':>4s} {'drop':>5s} | per sequence: RMSE median (runs <= 10%) / over median (runs <= 5%) / max over")
    table = []
    for rule, dm in rules:
        s = summary(score(R, rule, dm))
        table.append(dict(rule=rule, drop_margin=dm, by_sequence=s))
        cells = " | ".join(f"{k[:4]} {v['rmse_median']:5.1f} ({v['rmse_le_10']}/{v['runs']}) {v['over_median']:4.1f} ({v['over_le_5']}) {v['max_over']:4.1f}"
                           for k, v in s.items())
        print(f"{rule['start']:5.2f} {rule['n_min']:5d} {rule['learn']:5d} {rule['z']:4.2f} {rule.get('cap', 1.0):4.2f} {str(dm):>5s} | {cells}")
    if a.json:
        doc = {"benchmark": "adapt-start-replay", "runs": [r["file"] for r in R],
               "model": __doc__.split("\n\n")[1].replace("\n", " "), "rules": table}
        write_json_atomic(a.json, doc)


if __name__ == "__main__":
    main()

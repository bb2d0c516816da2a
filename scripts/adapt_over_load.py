#!/usr/bin/env python3
"""How a predictive adapt run's frames over T relate to the machine's load (issue 15; no GPU, no timing).

Reads `gazecast-bench adapt`'s per-frame CSVs (`*-frames.csv` beside their JSON, for target_ms)
and compares, in each run's predictive rows, the frames over T with the rest on two columns:
  sys_other_ms  other processes' CPU time during the frame: the machine's busy time from
                /proc/stat minus this process's own (cpu_run_ms). /proc/stat counts whole ticks
                (10 ms, all cores), so the column moves in steps of about 10 ms and can be
                negative by up to a tick: a frame's value is coarse, a run's distribution is not.
  cpu_wait_ms   the time this process's threads waited for a core (schedstat, exact).
Per run: the frames over T and their values; the same columns' median and p90 over the frames
not over T; AUC, the chance that an over-T frame's value exceeds a not-over frame's (ties count
half; 0.5: no relation, 1: every over-T frame above every other); and, over the frames that are
neither a transfer-function switch (and the frame after) nor among the first two, Spearman's
rank correlation of log(measured / predicted) with each column (the prediction's own error
against the load, whether or not the frame went over T). Pooled: all runs' frames together.

  scripts/adapt_over_load.py [FRAMES.csv ...] [--json OUT]
Default: the published adapt-{mandelbulb,highfreq,mri,mandelbulb-foveated}-frames.csv.
"""
import argparse
import csv
import json
import math
import os

from adapt_common import DATA_DIR, pct, write_json_atomic

RUNS = ["mandelbulb", "highfreq", "mri", "mandelbulb-foveated"]
COLUMNS = ["sys_other_ms", "cpu_wait_ms"]


def fnum(r, k):
    try:
        return float(r[k])
    except (KeyError, TypeError, ValueError):
        return float("nan")


def load(path):
    T = float(json.load(open(path.replace("-frames.csv", ".json")))["target_ms"])
    rows = [r for r in csv.DictReader(open(path)) if r["mode"] == "predictive"]
    return T, rows


def auc(over, rest):
    """P(a value of `over` > a value of `rest`), ties half; None without both."""
    if not over or not rest:
        return None
    s = sum((a > b) + 0.5 * (a == b) for a in over for b in rest)
    return s / (len(over) * len(rest))


def ranks(v):
    order = sorted(range(len(v)), key=lambda i: v[i])
    r = [0.0] * len(v)
    i = 0
    while i < len(v):
        j = i
        while j + 1 < len(v) and v[order[j + 1]] == v[order[i]]:
            j += 1
        for k in range(i, j + 1):
            r[order[k]] = 0.5 * (i + j) + 1
        i = j + 1
    return r


def spearman(x, y):
    if len(x) < 3:
        return None
    rx, ry = ranks(x), ranks(y)
    mx, my = sum(rx) / len(rx), sum(ry) / len(ry)
    sxy = sum((a - mx) * (b - my) for a, b in zip(rx, ry))
    sxx = sum((a - mx) ** 2 for a in rx)
    syy = sum((b - my) ** 2 for b in ry)
    return sxy / math.sqrt(sxx * syy) if sxx > 0 and syy > 0 else None


def steady(rows):
    """Indices of the frames that are not among the first two and not a switch or the frame after."""
    out, since = [], 99
    for i, r in enumerate(rows):
        since = 0 if r.get("tf_change") == "1" else since + 1
        if i >= 2 and since >= 2:
            out.append(i)
    return out


def analyse(T, rows):
    ms = [fnum(r, "frame_ms") for r in rows]
    pred = [fnum(r, "predicted_ms") for r in rows]
    over = [i for i, m in enumerate(ms) if m > T]
    rest = [i for i, m in enumerate(ms) if m <= T]
    out = {"target_ms": T, "frames": len(rows), "over": len(over),
           "over_frames": [{"frame": int(rows[i]["frame"]), "x_T": ms[i] / T,
                            "measured_over_predicted": ms[i] / pred[i] if pred[i] > 0 else None,
                            **{c: fnum(rows[i], c) for c in COLUMNS}} for i in over]}
    st = [i for i in steady(rows) if pred[i] > 0 and ms[i] > 0]
    for c in COLUMNS:
        v = [fnum(r, c) for r in rows]
        vo, vr = [v[i] for i in over], [v[i] for i in rest]
        out[c] = {"over_median": pct(vo, 50) if vo else None, "rest_median": pct(vr, 50), "rest_p90": pct(vr, 90),
                  "auc_over_vs_rest": auc(vo, vr),
                  "spearman_log_error": spearman([v[i] for i in st], [math.log(ms[i] / pred[i]) for i in st])}
    out["steady_frames"] = len(st)
    return out, (ms, pred, over, rest, st, rows)


def fmt(x, spec=".2f"):
    return "-" if x is None else format(x, spec)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("csv", nargs="*", help="frames CSVs (default: the published four)")
    ap.add_argument("--json", help="write the table here")
    a = ap.parse_args()
    paths = a.csv or [os.path.join(DATA_DIR, f"adapt-{n}-frames.csv") for n in RUNS]
    doc = {"runs": {}}
    pooled = {c: {"over": [], "rest": [], "x": [], "y": []} for c in COLUMNS}
    print("| run (T) | over T | over-T frames: frame x T (measured / predicted; sys_other, cpu_wait ms) |"
          " sys_other_ms: over / rest median (rest p90); AUC; Spearman with log error |"
          " cpu_wait_ms: over / rest median (rest p90); AUC; Spearman |")
    print("|---|---|---|---|---|")
    for p in paths:
        T, rows = load(p)
        res, (ms, pred, over, rest, st, rows) = analyse(T, rows)
        name = os.path.basename(p).replace("-frames.csv", "")
        doc["runs"][name] = res
        for c in COLUMNS:
            v = [fnum(r, c) for r in rows]
            pooled[c]["over"] += [v[i] for i in over]
            pooled[c]["rest"] += [v[i] for i in rest]
            pooled[c]["x"] += [v[i] for i in st]
            pooled[c]["y"] += [math.log(ms[i] / pred[i]) for i in st]
        frames = "; ".join(f"{f['frame']}: {f['x_T']:.3f} ({fmt(f['measured_over_predicted'])}x; "
                           f"{f['sys_other_ms']:.0f}, {f['cpu_wait_ms']:.1f})" for f in res["over_frames"])
        cells = []
        for c in COLUMNS:
            s = res[c]
            cells.append(f"{fmt(s['over_median'], '.1f')} / {s['rest_median']:.1f} ({s['rest_p90']:.1f}); "
                         f"{fmt(s['auc_over_vs_rest'])}; {fmt(s['spearman_log_error'])}")
        print(f"| {name} ({T:.0f} ms) | {res['over']} of {res['frames']} | {frames} | {cells[0]} | {cells[1]} |")
    cells = []
    doc["pooled"] = {}
    for c in COLUMNS:
        q = pooled[c]
        s = {"over_median": pct(q["over"], 50) if q["over"] else None, "rest_median": pct(q["rest"], 50),
             "rest_p90": pct(q["rest"], 90), "auc_over_vs_rest": auc(q["over"], q["rest"]),
             "spearman_log_error": spearman(q["x"], q["y"]), "over": len(q["over"]), "steady_frames": len(q["x"])}
        doc["pooled"][c] = s
        cells.append(f"{fmt(s['over_median'], '.1f')} / {s['rest_median']:.1f} ({s['rest_p90']:.1f}); "
                     f"{fmt(s['auc_over_vs_rest'])}; {fmt(s['spearman_log_error'])}")
    n_over = doc["pooled"]["sys_other_ms"]["over"]
    print(f"| pooled | {n_over} | | {cells[0]} | {cells[1]} |")
    if a.json:
        doc["inputs"] = [os.path.relpath(p) for p in paths]
        write_json_atomic(a.json, doc)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""What a dense frame's cost per unit of work depends on that the cost model does not count (issue 15; no GPU, no timing).

Reads `gazecast-bench adapt`'s per-frame CSVs and computes each frame's cost per unit of work,
sigma = frame_ms / (rays x (samples per ray at the frame's step + jumps + 2)) in ns, the quantity
the regressors learn (CostPredictor::work; rays = 512^2 x resolution^2), then:
  switch   for each run of the MRI sequence, its predictive frame 42 (the switch to haze, the
           one the model under-predicts): measured / predicted, its knobs, and sigma against the
           frame before it (the last under mri-warm), the frames after it under haze, and the
           no-adaption run's haze frames (step 1, full resolution);
  fit      within each run's transfer-function segment (a run's mode's frames between two
           switches, the first two frames of a mode left out, two-pass left out), least squares of
           log sigma on log step and log resolution, per sequence, for the frames where every
           sample is shaded and nothing is skipped (haze) and for the rest: how the cost per unit
           moves with the knobs at the same transfer function;
  replay   the linear regressor (CostPredictor's LinearRls: time = a x work + b x rays, forgetting
           0.95, trained frame by frame on each logged predictive run) with the work as logged and
           with the samples weighted by resolution^-beta: its log error sd and the MRI switch
           frames' measured / predicted.
  scripts/adapt_switch_cost.py [--data DIR] [--json OUT]
Default data: the published folder and its dev/adapt subfolder (dense runs only).
"""
import csv
import glob
import math
import os
from collections import defaultdict

from adapt_common import pct, replay_arguments, write_json_atomic

SEQS = ["mri", "mandelbulb", "highfreq"]


def runs(data):
    paths = sorted(glob.glob(os.path.join(data, "adapt-*-frames.csv")))
    paths += sorted(glob.glob(os.path.join(data, "dev", "adapt", "*-frames.csv")))
    out = []
    for p in paths:
        name = os.path.basename(p)
        if "foveated" in name or "-fov-" in name:
            continue
        seq = next((s for s in SEQS if s in name), None)
        rows = list(csv.DictReader(open(p)))
        if seq and rows and "estimated_jumps_per_ray" in rows[0]:
            out.append((p, seq, rows))
    return out


def frame(r):
    """(ms, predicted, step, res, samples per ray at the step, shaded, jumps, rays) or None."""
    try:
        v = [float(r[k]) for k in ("frame_ms", "predicted_ms", "step_factor", "resolution_scale",
                                   "estimated_samples_per_ray", "estimated_shaded_per_ray", "estimated_jumps_per_ray")]
    except (KeyError, ValueError):
        return None
    if v[0] <= 0 or v[4] <= 0:
        return None
    return v + [512 * 512 * v[3] * v[3]]


def sigma(f, beta=0.0):
    ms, _, _, res, spr, _, jumps, rays = f
    return ms / (rays * (spr * res ** -beta + jumps + 2)) * 1e6


def haze_like(f):
    return f[6] == 0 and f[5] >= 0.999 * f[4]


def switch_table(all_runs):
    out = []
    for p, seq, rows in all_runs:
        if seq != "mri":
            continue
        by_mode = defaultdict(list)
        for r in rows:
            by_mode[r["mode"]].append(r)
        pred = by_mode.get("predictive", [])
        if len(pred) < 50 or pred[42].get("tf_change") != "1":
            continue
        f42, f41 = frame(pred[42]), frame(pred[41])
        after = [sigma(frame(r)) for r in pred[43:50] if frame(r)]
        none_haze = [sigma(f) for f in map(frame, by_mode.get("none", [])) if f and haze_like(f)]
        if not (f42 and f41 and after and none_haze):
            continue
        base = pct(none_haze, 50)
        out.append({"run": os.path.relpath(p, os.path.dirname(p)), "measured_over_predicted": f42[0] / f42[1],
                    "step": f42[2], "resolution": f42[3], "sigma_42_ns": sigma(f42),
                    "sigma_41_ns": sigma(f41), "sigma_43_49_ns": pct(after, 50), "none_haze_sigma_ns": base,
                    "x_none_haze": sigma(f42) / base, "x_frame_41": sigma(f42) / sigma(f41)})
    return out


def fit(all_runs, select):
    """Within-segment least squares of log sigma on (log step, log res), per sequence."""
    res = {}
    for seq in SEQS:
        groups = defaultdict(list)
        for p, s, rows in all_runs:
            if s != seq:
                continue
            seg = defaultdict(int)
            for r in rows:
                m = r["mode"]
                if r.get("tf_change") == "1":
                    seg[m] += 1
                f = frame(r)
                if not f or int(r["frame"]) < 2 or r.get("passes", "1") != "1" or not select(f):
                    continue
                groups[(p, m, seg[m])].append((math.log(sigma(f)), math.log(f[2]), math.log(f[3])))
        X, Y = [], []
        for v in groups.values():
            if len(v) < 3:
                continue
            mean = [sum(x[i] for x in v) / len(v) for i in range(3)]
            for x in v:
                Y.append(x[0] - mean[0])
                X.append((x[1] - mean[1], x[2] - mean[2]))
        a = sum(x[0] * x[0] for x in X)
        b = sum(x[0] * x[1] for x in X)
        d = sum(x[1] * x[1] for x in X)
        c0 = sum(x[0] * y for x, y in zip(X, Y))
        c1 = sum(x[1] * y for x, y in zip(X, Y))
        det = a * d - b * b
        if len(Y) < 10 or abs(det) < 1e-12 or d < 1e-6:
            res[seq] = None
            continue
        ks, kr = (d * c0 - b * c1) / det, (a * c1 - b * c0) / det
        resid = [y - ks * x[0] - kr * x[1] for x, y in zip(X, Y)]
        res[seq] = {"frames": len(Y), "log_step": ks, "log_resolution": kr,
                    "resid_sd": math.sqrt(sum(e * e for e in resid) / len(resid)),
                    "within_sd": math.sqrt(sum(y * y for y in Y) / len(Y)),
                    "x_at_step7_res0.7": math.exp(ks * math.log(7) + kr * math.log(0.7))}
    return res


class Rls:
    """renderer/src/krls.cpp's LinearRls."""

    def __init__(self, n, lam=0.95, p0=1e4):
        self.n, self.lam = n, lam
        self.w = [0.0] * n
        self.P = [[p0 if i == j else 0.0 for j in range(n)] for i in range(n)]

    def predict(self, x):
        return sum(a * b for a, b in zip(self.w, x))

    def train(self, x, y):
        n, P = self.n, self.P
        px = [sum(P[i][j] * x[j] for j in range(n)) for i in range(n)]
        den = self.lam + sum(x[i] * px[i] for i in range(n))
        e = y - self.predict(x)
        for i in range(n):
            self.w[i] += px[i] / den * e
        for i in range(n):
            for j in range(n):
                P[i][j] = (P[i][j] - px[i] * px[j] / den) / self.lam


def replay(all_runs, beta):
    logs = defaultdict(list)
    switch = []
    for p, seq, rows in all_runs:
        pred = [r for r in rows if r["mode"] == "predictive"]
        rls = Rls(2)
        for i, r in enumerate(pred):
            f = frame(r)
            if not f:
                continue
            ms, _, _, res, spr, _, jumps, rays = f
            x = [rays * (spr * res ** -beta + jumps + 2) * 1e-6, rays * 1e-5]
            if i >= 3:
                y = rls.predict(x)
                if y > 0:
                    logs[seq].append(math.log(ms / y))
                    if seq == "mri" and int(r["frame"]) == 42 and r.get("tf_change") == "1":
                        switch.append(ms / y)
            rls.train(x, ms)

    def sd(v):
        m = sum(v) / len(v)
        return math.sqrt(sum((x - m) ** 2 for x in v) / len(v))

    return {"beta": beta, "sd_log": {s: sd(v) for s, v in logs.items()},
            "mri_switch_median": pct(switch, 50), "mri_switch_max": max(switch), "mri_switch_runs": len(switch)}


def main():
    a = replay_arguments(__doc__)
    all_runs = runs(a.data)
    doc = {"runs": len(all_runs), "switch": switch_table(all_runs),
           "fit_haze": fit(all_runs, haze_like), "fit_other": fit(all_runs, lambda f: not haze_like(f)),
           "replay": [replay(all_runs, b) for b in (0.0, 0.15, 0.3, 0.45)]}
    print(f"{doc['runs']} dense runs")
    print("MRI frame 42 (predictive): run, measured / predicted, step, resolution, sigma x frame 41, x the frames 43-49's,"
          " x no adaption's haze frames")
    for s in doc["switch"]:
        print(f"  {s['run']:40s} {s['measured_over_predicted']:.3f}  step {s['step']:.2f} res {s['resolution']:.3f}  "
              f"{s['x_frame_41']:.2f}  {s['sigma_42_ns'] / s['sigma_43_49_ns']:.2f}  {s['x_none_haze']:.2f}")
    for kind in ("fit_haze", "fit_other"):
        print(kind)
        for seq, r in doc[kind].items():
            if r:
                print(f"  {seq:10s} {r['frames']:5d} frames: log sigma ~ {r['log_step']:+.3f} log step "
                      f"{r['log_resolution']:+.3f} log res (resid sd {r['resid_sd']:.3f} of {r['within_sd']:.3f}); "
                      f"step 7 at resolution 0.7: x{r['x_at_step7_res0.7']:.2f}")
    print("linear replay: beta, sd log error per sequence, MRI switch measured / predicted median (max)")
    for r in doc["replay"]:
        sds = " ".join(f"{s} {v:.4f}" for s, v in sorted(r["sd_log"].items()))
        print(f"  {r['beta']:.2f}: {sds}; switch {r['mri_switch_median']:.3f} ({r['mri_switch_max']:.2f}, "
              f"{r['mri_switch_runs']} runs)")
    if a.json:
        write_json_atomic(a.json, doc)


if __name__ == "__main__":
    main()

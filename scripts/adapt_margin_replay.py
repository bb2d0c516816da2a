#!/usr/bin/env python3
"""Replay the predictive controller's margin rules offline on logged adapt runs (issue 15).

Reads every `*-frames.csv` with its JSON (target_ms) under --data (default docs/benchmarks/data,
dev/ included), takes each predictive run's logged per-frame prediction p and frame time m, and
asks what a different aim rule would have given, to first order: the ratio r = m / p of a frame is
taken as the rule's business-independent error; a frame the controller planned at its aim
(p >= 0.97 x the aim the current rule had then) would have been planned at the new aim instead
(p' = p x new / old), a frame held below the aim by the damping or the measured last frame keeps
p (or drops to a lower new aim), and its time is r x p'. The margin's inputs are the logged errors
of the eligible frames (from the fifth frame, not at a transfer-function switch), as in
AdaptController::observe. No GPU, no timing: the numbers do not depend on the machine's load.

  scripts/adapt_margin_replay.py [--data DIR] [--json OUT]
"""
import csv, glob, json, math, os, sys
from adapt_common import pct, replay_arguments, write_json_atomic


def load_runs(root):
    out = []
    files = sorted(glob.glob(os.path.join(root, "*frames.csv")) + glob.glob(os.path.join(root, "dev", "*", "*frames.csv")))
    for f in files:
        j = f.replace("-frames.csv", ".json")
        if not os.path.exists(j):
            continue
        try:
            T = json.load(open(j))["target_ms"]
            rows = [r for r in csv.DictReader(open(f)) if r["mode"] == "predictive"]
        except (KeyError, ValueError, json.JSONDecodeError) as e:
            print(f"{f}: skipped ({e})", file=sys.stderr)
            continue
        if not rows:
            continue
        out.append(dict(file=os.path.relpath(f, root), T=float(T),
                        m=[float(r["frame_ms"]) for r in rows], p=[float(r["predicted_ms"]) for r in rows],
                        tf=[r["tf_change"] == "1" for r in rows], step=[float(r["step_factor"]) for r in rows]))
    return out


def eligible(r, i):
    return i >= 4 and not r["tf"][i] and r["p"][i] > 0


def median_mad(z, window, bias_window=None, lo=0.6):
    """AdaptController::aim_ms: T / exp(median + z x 1.4826 MAD) of the last `window` log errors."""
    bw = bias_window or window

    def aim(logs):
        if len(logs[-bw:]) < max(3, bw // 4):
            return 0.85
        b = pct(logs[-bw:], 50)
        L = logs[-window:]
        m = pct(L, 50)
        sd = 1.4826 * pct([abs(x - m) for x in L], 50)
        return min(1.0, max(lo, math.exp(-(b + z * sd))))
    return aim


def quantile(q, window, lo=0.6):
    def aim(logs):
        L = logs[-window:]
        if len(L) < max(3, window // 4):
            return 0.85
        return min(1.0, max(lo, math.exp(-pct(L, q))))
    return aim


def ewma(alpha, z, window=24, lo=0.6):
    def aim(logs):
        L = logs[-window:]
        if len(L) < max(3, window // 4):
            return 0.85
        e = L[0]
        for x in L[1:]:
            e = alpha * x + (1 - alpha) * e
        m = pct(L, 50)
        sd = 1.4826 * pct([abs(x - m) for x in L], 50)
        return min(1.0, max(lo, math.exp(-(e + z * sd))))
    return aim


CURRENT = median_mad(1.75, 24)  # the rule the logged runs were planned with


def replay(r, rule, recover=0.0, free=False):
    """New frame times of run r under `rule`. recover: aim this much higher after a frame < 0.8 T.
    free: frames held below the aim reach the new aim too (as if damping and evidence were off)."""
    T, m, p = r["T"], r["m"], r["p"]
    logs_old, logs, out = [], [], []
    for i in range(len(m)):
        a = CURRENT(logs_old) * T
        a2 = rule(logs) * T
        if recover and out and out[-1] < 0.8 * T:
            a2 = min(T, a2 * (1 + recover))
        if i == 0 or p[i] <= 0:
            mi = m[i]
        else:
            ratio = m[i] / p[i]
            jump = 0.8 if r["tf"][i] else 1.0  # a switch frame aims up to 1.25x lower
            if p[i] >= 0.97 * a * jump or free:
                pn = p[i] * a2 / a if p[i] >= 0.97 * a * jump else (a2 * jump if a2 * jump > p[i] else min(p[i], a2 * jump))
            else:
                pn = min(p[i], a2 * jump)
            mi = ratio * pn
        out.append(mi)
        if eligible(r, i):
            logs_old.append(math.log(m[i] / p[i]))
            logs.append(math.log(m[i] / p[i]))
    return out


def score(R, rule, **kw):
    se = n = over = runs_over = 0
    rmse, maxo = [], []
    for r in R:
        out = replay(r, rule, **kw)
        T = r["T"]
        s = sum((x - T) ** 2 for x in out)
        o = sum(x > T for x in out)
        se += s / T / T
        n += len(out)
        over += o
        runs_over += o / len(out) > 0.05
        rmse.append(math.sqrt(s / len(out)) / T)
        maxo.append(max(0.0, max(out) - T) / T)
    return {"rmse_pooled_pct": 100 * math.sqrt(se / n), "rmse_median_pct": 100 * pct(rmse, 50),
            "over_pct": 100 * over / n, "runs_over_5pct": runs_over, "max_over_median_pct": 100 * pct(maxo, 50)}


RULES = [
    ("median + 1.75 MAD, 24 frames (before session 9)", lambda: median_mad(1.75, 24), {}),
    ("median + 1.7 MAD, 40 frames (session 9 default)", lambda: median_mad(1.7, 40), {}),
    ("median + 1.65 MAD, 40 frames", lambda: median_mad(1.65, 40), {}),
    ("median + 1.75 MAD, 40 frames", lambda: median_mad(1.75, 40), {}),
    ("median + 1.75 MAD, 12 frames", lambda: median_mad(1.75, 12), {}),
    ("median + 1.75 MAD, 60 frames", lambda: median_mad(1.75, 60), {}),
    ("median + 1.0 MAD, 24 frames", lambda: median_mad(1.0, 24), {}),
    ("median + 1.5 MAD, 24 frames", lambda: median_mad(1.5, 24), {}),
    ("median + 2.0 MAD, 24 frames", lambda: median_mad(2.0, 24), {}),
    ("median of the last 3 + 1.75 MAD of 24", lambda: median_mad(1.75, 24, bias_window=3), {}),
    ("median of the last 6 + 1.75 MAD of 24", lambda: median_mad(1.75, 24, bias_window=6), {}),
    ("median of 24 + 1.65 MAD of 40", lambda: median_mad(1.65, 40, bias_window=24), {}),
    ("EWMA 0.2 of the errors + 1.75 MAD of 24", lambda: ewma(0.2, 1.75), {}),
    ("quantile 0.90 of 24", lambda: quantile(90, 24), {}),
    ("quantile 0.95 of 24", lambda: quantile(95, 24), {}),
    ("quantile 0.95 of 40", lambda: quantile(95, 40), {}),
    ("before + 3% after a frame < 0.8 T", lambda: median_mad(1.75, 24), {"recover": 0.03}),
    ("before + 6% after a frame < 0.8 T", lambda: median_mad(1.75, 24), {"recover": 0.06}),
    ("before, damping and evidence off", lambda: median_mad(1.75, 24), {"free": True}),
]


def main():
    a = replay_arguments(__doc__)
    R = load_runs(a.data)
    if not R:
        sys.exit(f"adapt_margin_replay: no predictive runs under {a.data}")
    logs = [math.log(r["m"][i] / r["p"][i]) for r in R for i in range(len(r["m"])) if eligible(r, i)]
    mu = sum(logs) / len(logs)
    sd = math.sqrt(sum((x - mu) ** 2 for x in logs) / (len(logs) - 1))
    robust = 1.4826 * pct([abs(x - pct(logs, 50)) for x in logs], 50)
    subsets = {"all": R, "published": [r for r in R if not r["file"].startswith("dev")],
               "mandelbulb": [r for r in R if "mandelbulb" in r["file"] and "foveated" not in r["file"]],
               "highfreq": [r for r in R if "highfreq" in r["file"]],
               "mri": [r for r in R if "mri" in r["file"]],
               "foveated": [r for r in R if "foveated" in r["file"]]}
    table = []
    print(f"{len(R)} predictive runs, {len(logs)} eligible frames: log error sd {sd:.3f}, robust {robust:.3f}, "
          f"p95 {pct(logs, 95):.3f}")
    print(f"{'rule':48s} {'RMSE':>6s} {'med':>6s} {'over':>6s} {'runs>5%':>7s} {'maxover':>7s}")
    for name, mk, kw in RULES:
        row = {"rule": name, **{k: score(v, mk(), **kw) for k, v in subsets.items()}}
        s = row["all"]
        print(f"{name:48s} {s['rmse_pooled_pct']:6.2f} {s['rmse_median_pct']:6.2f} {s['over_pct']:6.2f} "
              f"{s['runs_over_5pct']:7d} {s['max_over_median_pct']:7.1f}")
        table.append(row)
    if a.json:
        doc = {"benchmark": "adapt-margin-replay", "runs": [r["file"] for r in R], "eligible_frames": len(logs),
               "log_error": {"sd": sd, "robust_sd": robust, "p95": pct(logs, 95), "p99": pct(logs, 99)},
               "model": __doc__.split("\n\n")[1].replace("\n", " "), "rules": table}
        write_json_atomic(a.json, doc)


if __name__ == "__main__":
    main()

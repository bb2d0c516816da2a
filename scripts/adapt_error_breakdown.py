#!/usr/bin/env python3
"""Where a predictive adapt run's squared error to T goes (issue 15; no GPU, no timing).

Reads `gazecast-bench adapt`'s per-frame CSVs (`*-frames.csv` beside their JSON, for target_ms)
and splits each predictive run's squared error sum((m_i - T) / T)^2, whose mean is RMSE^2, by the
frame's kind, first match wins:
  first     frames 0 and 1 (the warm start's first plans);
  machine   the process lost CPU to others: its threads waited >= 10 ms for a core, or >= 10% of
            the frame (cpu_wait_ms; other processes' CPU time, sys_other_ms, is no sign by itself:
            they may run on a core the frame's serial parts leave idle); these are the frames
            real-time scheduling removes;
  switch    a transfer-function switch (tf_change) and the two frames after it (the controller's
            recovery: the first frame at the new function is planned from the model alone);
  knob      the resolution scale or the foveation level changed from the frame before;
  tail      |log(m / p)| above 2.5 robust deviations of the run's log errors (a model miss that
            is none of the above);
  typical   the rest. Its share splits into the margin (n x the mean of (m - T) / T squared: how
            far below T the aim keeps the typical frame) and the spread around that mean.
For each run it also fits the typical frames' log error to the machine's own columns (least
squares on sys_other_ms / m and cpu_wait_ms / m) to say how much of the spread is other
processes' CPU time, and replays what RMSE would be with each kind at its prediction
(m := p, or, for the first frames, the typical frame's mean) and with the typical frames' margin
closed to what a log error of the noise floor's size needs.

  scripts/adapt_error_breakdown.py [FRAMES.csv ...] [--json OUT] [--quiet]
Default: the published adapt-{mandelbulb,highfreq,mri,mandelbulb-foveated}-frames.csv.
"""
import argparse, csv, json, math, os, sys
from adapt_common import DATA_DIR, pct, write_json_atomic

DATA = DATA_DIR
KINDS = ["first", "machine", "switch", "knob", "tail", "typical"]


def fnum(r, k, default=-1.0):
    try:
        return float(r.get(k, default))
    except (TypeError, ValueError):
        return default


def load(path):
    j = path.replace("-frames.csv", ".json")
    T = float(json.load(open(j))["target_ms"])
    rows = [r for r in csv.DictReader(open(path)) if r["mode"] == "predictive"]
    return T, rows


def classify(rows):
    m = [fnum(r, "frame_ms") for r in rows]
    p = [fnum(r, "predicted_ms") for r in rows]
    logs = [math.log(a / b) for a, b in zip(m, p) if a > 0 and b > 0]
    med = pct(logs, 50)
    rsd = 1.4826 * pct([abs(x - med) for x in logs], 50)
    tf = [r.get("tf_change") == "1" for r in rows]
    kinds = []
    since_switch = 99
    for i, r in enumerate(rows):
        since_switch = 0 if tf[i] else since_switch + 1
        wait, other = fnum(r, "cpu_wait_ms"), fnum(r, "sys_other_ms")
        res, fov = fnum(r, "resolution_scale"), fnum(r, "foveation_scale")
        prev = rows[i - 1] if i > 0 else None
        knob = prev is not None and (res != fnum(prev, "resolution_scale") or fov != fnum(prev, "foveation_scale"))
        lr = math.log(m[i] / p[i]) if m[i] > 0 and p[i] > 0 else 0.0
        if i < 2:
            k = "first"
        elif wait >= 10 or wait >= 0.10 * m[i]:
            k = "machine"
        elif since_switch <= 2:
            k = "switch"
        elif knob:
            k = "knob"
        elif abs(lr - med) > 2.5 * rsd:
            k = "tail"
        else:
            k = "typical"
        kinds.append(k)
    return m, p, kinds, med, rsd


def lstsq2(x1, x2, y):
    """y ~ a + b1 x1 + b2 x2; returns (coefficients, r^2)."""
    n = len(y)
    if n < 6:
        return (0, 0, 0), 0.0
    X = [[1.0, a, b] for a, b in zip(x1, x2)]
    A = [[sum(X[k][i] * X[k][j] for k in range(n)) for j in range(3)] for i in range(3)]
    v = [sum(X[k][i] * y[k] for k in range(n)) for i in range(3)]
    for i in range(3):  # ridge for a constant column (e.g. wait all zero)
        A[i][i] += 1e-9
    # Gaussian elimination
    M = [A[i][:] + [v[i]] for i in range(3)]
    for c in range(3):
        piv = max(range(c, 3), key=lambda r: abs(M[r][c]))
        M[c], M[piv] = M[piv], M[c]
        for r in range(3):
            if r != c and M[c][c] != 0:
                f = M[r][c] / M[c][c]
                M[r] = [a - f * b for a, b in zip(M[r], M[c])]
    coef = [M[i][3] / M[i][i] if M[i][i] else 0.0 for i in range(3)]
    fit = [coef[0] + coef[1] * a + coef[2] * b for a, b in zip(x1, x2)]
    ybar = sum(y) / n
    ss = sum((a - ybar) ** 2 for a in y)
    sr = sum((a - f) ** 2 for a, f in zip(y, fit))
    return tuple(coef), (1 - sr / ss) if ss > 0 else 0.0


def rmse(T, m):
    return math.sqrt(sum(((x - T) / T) ** 2 for x in m) / len(m))


def analyse(path, floor_sd=0.04, z=1.7):
    T, rows = load(path)
    m, p, kinds, med, rsd = classify(rows)
    n = len(m)
    se = [((x - T) / T) ** 2 for x in m]
    total = sum(se)
    by = {k: {"frames": [i for i in range(n) if kinds[i] == k]} for k in KINDS}
    for k in KINDS:
        idx = by[k]["frames"]
        by[k]["share_of_squared_error"] = sum(se[i] for i in idx) / total if total else 0
        by[k]["count"] = len(idx)
    typ = by["typical"]["frames"]
    e_typ = [(m[i] - T) / T for i in typ]
    mean_e = sum(e_typ) / len(e_typ) if e_typ else 0
    margin_se = len(e_typ) * mean_e ** 2
    spread_se = sum((e - mean_e) ** 2 for e in e_typ)
    lr_typ = [math.log(m[i] / p[i]) for i in typ]
    sd_typ = (sum((x - sum(lr_typ) / len(lr_typ)) ** 2 for x in lr_typ) / max(1, len(lr_typ) - 1)) ** 0.5 if lr_typ else 0
    other = [fnum(rows[i], "sys_other_ms") / m[i] for i in typ]  # for the fit only
    wait = [fnum(rows[i], "cpu_wait_ms") / m[i] for i in typ]
    coef, r2 = lstsq2(other, wait, lr_typ)
    # Counterfactuals: each kind at its prediction (the first frames at the typical frame's mean).
    typ_mean_ms = T * (1 + mean_e)
    cf = {}
    for k in ["first", "machine", "switch", "knob", "tail"]:
        mm = list(m)
        for i in by[k]["frames"]:
            mm[i] = typ_mean_ms if k == "first" else min(p[i], T)
        cf[k] = rmse(T, mm)
    mm = list(m)
    for k in ["first", "machine", "switch", "knob", "tail"]:
        for i in by[k]["frames"]:
            mm[i] = typ_mean_ms if k == "first" else min(p[i], T)
    cf["all_but_typical"] = rmse(T, mm)
    # The typical frames at the aim a log error of the noise floor's size would allow, with their
    # spread scaled down to it: what 10% would take if everything else were removed too.
    aim_floor = math.exp(-z * floor_sd)
    mm2 = list(mm)
    scale = floor_sd / sd_typ if sd_typ > 0 else 1
    lr_mean = sum(lr_typ) / len(lr_typ) if lr_typ else 0
    for i in typ:
        mm2[i] = T * aim_floor * math.exp((math.log(m[i] / p[i]) - lr_mean) * scale)
    cf["all_but_typical_and_typical_at_floor"] = rmse(T, mm2)
    for k in KINDS:
        by[k]["frames"] = [int(i) for i in by[k]["frames"]]
    return {
        "file": os.path.relpath(path, DATA) if path.startswith(DATA) else path,
        "target_ms": T,
        "frames": n,
        "rmse_fraction_of_T": rmse(T, m),
        "log_error_median": med,
        "log_error_robust_sd": rsd,
        "kinds": by,
        "typical": {
            "mean_fraction_of_T": 1 + mean_e,
            "margin_share_of_squared_error": margin_se / total if total else 0,
            "spread_share_of_squared_error": spread_se / total if total else 0,
            "log_error_sd": sd_typ,
            "fit_on_machine_columns": {"coef_const_other_wait": coef, "r2": r2},
        },
        "rmse_if": cf,
        "noise_floor_sd_assumed": floor_sd,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", nargs="*")
    ap.add_argument("--json")
    ap.add_argument("--floor-sd", type=float, default=0.04, help="noise floor's log sd for the last counterfactual")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args()
    files = a.csv or [os.path.join(DATA, f"adapt-{s}-frames.csv") for s in ["mandelbulb", "highfreq", "mri", "mandelbulb-foveated"]]
    out = []
    for f in files:
        try:
            out.append(analyse(f, a.floor_sd))
        except (OSError, KeyError, ValueError, ZeroDivisionError) as e:
            print(f"{f}: skipped ({e})", file=sys.stderr)
    if not a.quiet:
        for r in out:
            k = r["kinds"]
            print(f"{r['file']}: T {r['target_ms']:.0f} RMSE {100*r['rmse_fraction_of_T']:.1f}%  "
                  + "  ".join(f"{x} {k[x]['count']}:{100*k[x]['share_of_squared_error']:.0f}%" for x in KINDS)
                  + f"  | typical at {r['typical']['mean_fraction_of_T']:.3f} T (margin {100*r['typical']['margin_share_of_squared_error']:.0f}%,"
                  f" spread {100*r['typical']['spread_share_of_squared_error']:.0f}%), log sd {r['typical']['log_error_sd']:.3f},"
                  f" machine-columns r2 {r['typical']['fit_on_machine_columns']['r2']:.2f}")
            print("   RMSE if at prediction: " + "  ".join(f"{x} {100*v:.1f}%" for x, v in r["rmse_if"].items()))
            for x in ["machine", "switch", "tail", "knob"]:
                if k[x]["frames"]:
                    print(f"   {x} frames: {k[x]['frames']}")
    if a.json:
        write_json_atomic(a.json, {"script": "scripts/adapt_error_breakdown.py", "runs": out})


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Replay the predictive controller's measured-evidence rule offline on logged adapt runs (issue 15).

AdaptController::plan lets the step get more than 20% finer in one frame (the thesis' damping)
only as far as the last frame's measured time supports: with nothing visible changed (work at
the last knobs 0.85-1.18x the last frame's), the finest step whose time, extrapolated from the
last frame's, fits the aim. Until session 10 that extrapolation took time proportional to
1 / step; this asks what the cost model's own work would have given instead (time proportional
to rays x (samples per ray / step + jumps per ray + 2), the last frame's situation scaled to
this one's: `work`), on the logged frames, to first order:

  * (pairs) over consecutive frames at one resolution and mask whose step changed by > 15%, how
    each rule's extrapolated time compares with the measured one (log residual: mean, sd, and
    how often the frame took longer than the rule said);
  * (replay) each predictive run replayed frame by frame: a frame whose logged step sat at the
    logged floor (the old rule bound it) is replanned at the floor the new rule gives after the
    replayed frame before, or where its prediction - scaled along the cost model's work - meets
    the aim, whichever is coarser; its time is its logged measured / predicted ratio times the
    scaled prediction. Frames the rule did not bind keep their knobs unless the new floor is
    coarser. The aim is rebuilt from the logged ratios (median + 1.7 robust deviations of 40).

No GPU, no timing: the numbers do not depend on the machine's load.

  scripts/adapt_evidence_replay.py [--data DIR] [--json OUT]
"""
import csv, glob, json, math, os, sys
from adapt_common import pct, replay_arguments, write_json_atomic

MIN_STEP, MAX_STEP, FINER, SETUP = 0.25, 8.0, 0.8, 2.0


def files(root):
    return sorted(glob.glob(os.path.join(root, "*frames.csv")) + glob.glob(os.path.join(root, "dev", "*frames.csv"))
                  + glob.glob(os.path.join(root, "dev", "*", "*frames.csv")))


def fl(r, k):
    return float(r[k])


def work(spr, jumps, step, res):
    return res * res * (spr / max(step, 1e-3) + jumps + SETUP)


def step_for_work(spr, jumps, res, target_work):
    """The step at which work(spr, jumps, step, res) = target_work; None if no step gets there."""
    per_ray = target_work / (res * res) - jumps - SETUP
    return spr / per_ray if per_ray > 0 else None


def rows_of(f, mode):
    try:
        rows = [r for r in csv.DictReader(open(f)) if r["mode"] == mode]
    except (OSError, KeyError, csv.Error):
        return []
    if not rows or "estimated_jumps_per_ray" not in rows[0]:
        return []
    return rows


def pairs(root):
    out = []
    for f in files(root):
        for mode in ["predictive", "last-frame"]:
            R = rows_of(f, mode)
            for a, b in zip(R, R[1:]):
                try:
                    if int(float(a.get("passes", 1))) != 1 or int(float(b.get("passes", 1))) != 1 or b["tf_change"] == "1":
                        continue
                    if a["resolution_scale"] != b["resolution_scale"] or a["foveation_scale"] != b["foveation_scale"]:
                        continue
                    sa, sb, res = fl(a, "step_factor"), fl(b, "step_factor"), fl(a, "resolution_scale")
                    if abs(math.log(sb / sa)) < 0.15:
                        continue
                    spa, ja, spb, jb = (fl(a, "estimated_samples_per_ray"), fl(a, "estimated_jumps_per_ray"),
                                        fl(b, "estimated_samples_per_ray"), fl(b, "estimated_jumps_per_ray"))
                    ratio = work(spb, jb, sa, res) / work(spa, ja, sa, res)
                    if not 0.85 < ratio < 1.18:
                        continue
                    y = math.log(fl(b, "frame_ms") / fl(a, "frame_ms"))
                    old = math.log(ratio) + math.log(sa / sb)
                    new = math.log(work(spb, jb, sb, res) / work(spa, ja, sa, res))
                    out.append((y, old, new, sb < sa, math.log(sa / sb)))
                except (ValueError, KeyError, ZeroDivisionError):
                    pass
    return out


def pair_stats(P):
    res = {}
    for name, sel in [("all", P), ("finer", [p for p in P if p[3]]), ("finer_by_over_1.35x", [p for p in P if p[3] and p[4] > 0.3]),
                      ("coarser", [p for p in P if not p[3]])]:
        row = {"pairs": len(sel)}
        for j, lab in [(1, "one_over_step"), (2, "work")]:
            r = [p[0] - p[j] for p in sel]
            n = max(1, len(r))
            mu = sum(r) / n
            row[lab] = {"mean_log_residual": mu, "sd": (sum((x - mu) ** 2 for x in r) / n) ** 0.5,
                        "slower_than_said": sum(1 for x in r if x > 0) / n}
        res[name] = row
    return res


def aims(T, m, p, tf, z=1.7, window=40):
    logs, out = [], []
    for i in range(len(m)):
        L = logs[-window:]
        if len(L) < max(3, window // 4):
            a = 0.85
        else:
            med = pct(L, 50)
            sd = 1.4826 * pct([abs(x - med) for x in L], 50)
            a = min(1.0, max(0.6, math.exp(-(med + z * sd))))
        out.append(a * T)
        if i >= 4 and not tf[i] and p[i] > 0:
            logs.append(math.log(m[i] / p[i]))
    return out


def floor_step(rule, last_step, last_ms, last_work, spr, jumps, res, aim, T, same):
    """AdaptController's finest_step for a frame at the same resolution and mask as the last."""
    if not same:
        return None
    damped = FINER * last_step
    r = work(spr, jumps, last_step, res) / last_work
    if 0.85 < r < 1.18:
        if rule == "one_over_step":
            ev = last_step * last_ms * r / aim
        else:
            ev = step_for_work(spr, jumps, res, aim * last_work / last_ms)
        if ev is not None:
            damped = min(damped, ev)
        if last_ms * r > T:
            damped = last_step
    return max(MIN_STEP, damped)


def replay_run(T, R, rule):
    m = [fl(r, "frame_ms") for r in R]
    p = [fl(r, "predicted_ms") for r in R]
    tf = [r["tf_change"] == "1" for r in R]
    st = [fl(r, "step_factor") for r in R]
    res = [fl(r, "resolution_scale") for r in R]
    fov = [r["foveation_scale"] for r in R]
    spr = [fl(r, "estimated_samples_per_ray") for r in R]
    jm = [fl(r, "estimated_jumps_per_ray") for r in R]
    A = aims(T, m, p, tf)
    out_m, out_s = list(m), list(st)
    changed = 0
    for i in range(1, len(m)):
        same = res[i] == res[i - 1] and fov[i] == fov[i - 1]
        if not same or p[i] <= 0:
            continue
        lw_log = work(spr[i - 1], jm[i - 1], st[i - 1], res[i - 1])
        f_log = floor_step("one_over_step", st[i - 1], m[i - 1], lw_log, spr[i], jm[i], res[i], A[i], T, True)
        lw = work(spr[i - 1], jm[i - 1], out_s[i - 1], res[i - 1])
        f_new = floor_step(rule, out_s[i - 1], out_m[i - 1], lw, spr[i], jm[i], res[i], A[i], T, True)
        bound = abs(st[i] - f_log) <= 1e-3 * st[i] and st[i] > MIN_STEP * 1.0001
        s_new = st[i]
        if bound:
            # The model wanted this step or finer: where its prediction, scaled along the work, meets the aim.
            s_model = step_for_work(spr[i], jm[i], res[i], work(spr[i], jm[i], st[i], res[i]) * A[i] / p[i]) if p[i] < A[i] else st[i]
            s_model = st[i] if s_model is None else min(st[i], max(MIN_STEP, s_model))
            s_new = max(s_model, f_new)
        elif f_new > st[i]:
            s_new = f_new
        s_new = min(MAX_STEP, s_new)
        if abs(s_new - st[i]) > 1e-6 * st[i]:
            changed += 1
            p_new = p[i] * work(spr[i], jm[i], s_new, res[i]) / work(spr[i], jm[i], st[i], res[i])
            out_m[i] = m[i] / p[i] * p_new
            out_s[i] = s_new
    return out_m, out_s, changed


def main():
    a = replay_arguments(__doc__)
    P = pairs(a.data)
    ps = pair_stats(P)
    print(f"{len(P)} consecutive-frame pairs (step changed > 15%, same resolution and mask, work at the last knobs 0.85-1.18x)")
    for k, row in ps.items():
        print(f"  {k:20s} n={row['pairs']:5d}  1/step: mean {row['one_over_step']['mean_log_residual']:+.3f} sd {row['one_over_step']['sd']:.3f}"
              f" slower {100*row['one_over_step']['slower_than_said']:.0f}%   work: mean {row['work']['mean_log_residual']:+.3f}"
              f" sd {row['work']['sd']:.3f} slower {100*row['work']['slower_than_said']:.0f}%")
    runs = []
    for f in files(a.data):
        j = f.replace("-frames.csv", ".json")
        R = rows_of(f, "predictive")
        if not R or not os.path.exists(j):
            continue
        try:
            doc = json.load(open(j))
            if doc.get("evidence", "step") != "step":
                continue  # planned with the work rule already: not a log of the 1 / step rule
            T = float(doc["target_ms"])
            base, _, _ = replay_run(T, R, "one_over_step")
            new, steps, changed = replay_run(T, R, "work")
        except (KeyError, ValueError, ZeroDivisionError, json.JSONDecodeError) as e:
            print(f"{f}: skipped ({e})", file=sys.stderr)
            continue
        rm = lambda v: math.sqrt(sum(((x - T) / T) ** 2 for x in v) / len(v))
        runs.append({"file": os.path.relpath(f, a.data), "T": T, "frames": len(R), "changed": changed,
                     "rmse_logged": rm([fl(r, "frame_ms") for r in R]), "rmse_replayed_old": rm(base), "rmse_replayed_new": rm(new),
                     "over_logged": sum(fl(r, "frame_ms") > T for r in R), "over_new": sum(x > T for x in new),
                     "max_over_logged": max(0, max(fl(r, "frame_ms") for r in R) - T) / T, "max_over_new": max(0, max(new) - T) / T,
                     "mean_step_logged": sum(fl(r, "step_factor") for r in R) / len(R), "mean_step_new": sum(steps) / len(steps)})
    if not runs:
        sys.exit("adapt_evidence_replay: no predictive runs")
    def pooled(sel, k):
        return 100 * math.sqrt(sum(r[k] ** 2 * r["frames"] for r in sel) / sum(r["frames"] for r in sel))
    groups = {"all": runs, "published": [r for r in runs if not r["file"].startswith("dev")]}
    for s in ["mandelbulb", "highfreq", "mri", "foveated"]:
        groups[s] = [r for r in runs if s in r["file"] and (s != "mandelbulb" or "foveated" not in r["file"])]
    summary = {}
    print(f"{len(runs)} predictive runs replayed")
    for g, sel in groups.items():
        if not sel:
            continue
        n = sum(r["frames"] for r in sel)
        row = {"runs": len(sel), "rmse_pooled_old_pct": pooled(sel, "rmse_replayed_old"), "rmse_pooled_new_pct": pooled(sel, "rmse_replayed_new"),
               "over_old_pct": 100 * sum(r["over_logged"] for r in sel) / n, "over_new_pct": 100 * sum(r["over_new"] for r in sel) / n,
               "runs_rmse_lower": sum(r["rmse_replayed_new"] < r["rmse_replayed_old"] - 1e-9 for r in sel),
               "runs_rmse_higher": sum(r["rmse_replayed_new"] > r["rmse_replayed_old"] + 1e-9 for r in sel),
               "frames_changed": sum(r["changed"] for r in sel),
               "mean_step_old": sum(r["mean_step_logged"] for r in sel) / len(sel), "mean_step_new": sum(r["mean_step_new"] for r in sel) / len(sel)}
        summary[g] = row
        print(f"  {g:11s} runs {row['runs']:3d}: RMSE pooled {row['rmse_pooled_old_pct']:.2f} -> {row['rmse_pooled_new_pct']:.2f}% of T,"
              f" over T {row['over_old_pct']:.2f} -> {row['over_new_pct']:.2f}%, lower/higher in {row['runs_rmse_lower']}/{row['runs_rmse_higher']} runs,"
              f" {row['frames_changed']} frames replanned, mean step {row['mean_step_old']:.2f} -> {row['mean_step_new']:.2f}")
    if a.json:
        write_json_atomic(a.json, {"benchmark": "adapt-evidence-replay", "pairs": ps, "summary": summary, "runs": runs})


if __name__ == "__main__":
    main()

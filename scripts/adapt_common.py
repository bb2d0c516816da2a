"""Helpers shared by the adapt scripts (adapt_margin_replay.py, adapt_evidence_replay.py,
adapt_error_breakdown.py, adapt_start_replay.py, adapt_over_load.py, adapt_switch_cost.py), which
read the adapt benchmark's logged runs offline."""
import argparse
import json
import math
import os

# The published benchmark data, where the scripts find the logged runs by default.
DATA_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "docs", "benchmarks", "data")


def pct(v, q):
    """The q-th percentile (0-100) of v, linear between the closest ranks; 0 for no values."""
    v = sorted(v)
    if not v:
        return 0.0
    k = (len(v) - 1) * q / 100.0
    f = math.floor(k)
    c = min(f + 1, len(v) - 1)
    return v[f] + (v[c] - v[f]) * (k - f)


def write_json_atomic(path, doc):
    """Writes doc as JSON to path through a temporary file renamed over it, so an interrupted
    run never leaves a half-written file where a good one was."""
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(doc, fh, indent=1)
    os.replace(tmp, path)


def replay_arguments(doc):
    """The replay scripts' command line: --data (the logged runs' folder) and --json (where to
    write the result); doc is the script's docstring, whose first line is its description."""
    ap = argparse.ArgumentParser(description=doc.split("\n")[0])
    ap.add_argument("--data", default=DATA_DIR, help="folder of the logged adapt runs")
    ap.add_argument("--json", help="write the table here")
    return ap.parse_args()

"""Helpers shared by the adapt scripts (adapt_margin_replay.py, adapt_evidence_replay.py,
adapt_error_breakdown.py), which read the adapt benchmark's logged runs offline."""
import math


def pct(v, q):
    """The q-th percentile (0-100) of v, linear between the closest ranks; 0 for no values."""
    v = sorted(v)
    if not v:
        return 0.0
    k = (len(v) - 1) * q / 100.0
    f = math.floor(k)
    c = min(f + 1, len(v) - 1)
    return v[f] + (v[c] - v[f]) * (k - f)

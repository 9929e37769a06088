"""The one significance test ExploreNav's comparisons use: the two-sided exact sign test on paired differences.

Claims pair agents by house (explorenav.analysis.claims), probes pair episodes (explorenav.tasks.paths_probe);
both call this function, so "shown" means the same everywhere (docs/claims.md).
"""

from __future__ import annotations

import math


def sign_test_p(diffs: list[float]) -> float:
    """Two-sided exact sign test: how likely a split of the differences at least this lopsided is when up and down
    are equally likely (ties dropped; 1.0 when every difference is a tie)."""
    up, down = sum(d > 0 for d in diffs), sum(d < 0 for d in diffs)
    n, k = up + down, min(up, down)
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2**n)

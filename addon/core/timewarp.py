"""Dynamic time warping with a slope limit, banded coarse to fine: a monotone map between two clips' times.

Two sequences of feature rows (one per grid point of each clip, both grids evenly spaced)
are registered by a path of cells (i, j) from (0, 0) to (n-1, m-1) that minimises the
summed distance of the rows it pairs. The path moves only by the steps (1, 1), (1, 2),
(2, 1), (1, 3) and (3, 1): every step advances both clips, so the map is monotone and
each of its pieces has a slope between 1/3 and 3 (Kovar & Gleicher, "Flexible automatic
motion blending with registration curves", 2003, limit the slope the same way). A step
costs its cell's distance times its Manhattan length, so every path weighs n + m - 2 in
all and long steps are neither favoured nor penalised.

Every step advances the first clip, so a row of the dynamic programme depends only on
the three rows before it: rows are computed in order, each one vectorised over its cells.

Cost: coarse to fine like FastDTW (Salvador & Chan, 2007): both sequences averaged in pairs
``levels`` times, the path found on that coarsest level, then at each finer level only in a
band of RADIUS cells around the coarser path (its cells doubled). Averaging stops at
``levels`` (the caller keeps a few samples per stride) because a coarser average blurs
every phase of a periodic motion into one and the path would lock onto the wrong cycle.
The coarsest level is solved on the full grid when the first sequence has at most COARSE
rows, else in a band of ``band`` rows either side of the straight line from start to end
(the clips' mean pace). Each level costs its rows times its band's width, so the whole is
linear in the clips' length.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .errors import InputError

SLOPE_MIN, SLOPE_MAX = 1.0 / 3.0, 3.0
STEPS = np.array([(1, 1), (1, 2), (2, 1), (1, 3), (3, 1)])
STEP_WEIGHT = STEPS.sum(axis=1).astype(float)
COARSE = 128        # rows of the coarsest level, solved on the full grid
RADIUS = 4          # cells on either side of the coarser path searched at the next level
CHUNK = 256         # rows whose distances are computed in one block

# (values_a (n, D), weights_a (n, D), values_b (m, D)) -> (n, m) distances
PairCosts = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def warp_path(a: tuple, b: tuple, pair_costs: PairCosts, levels: int = 2, band: int = 24) -> tuple:
    """(i, j) int arrays: the cheapest slope-limited path through sequences ``a`` = (values, weights)
    and ``b`` = (values, weights), from (0, 0) to both ends, found coarse to fine."""
    n, m = len(a[0]), len(b[0])
    _check_reachable(n, m)
    pyramid = [(a, b)]
    while len(pyramid) <= levels and len(pyramid[-1][0][0]) > COARSE // 2 and len(pyramid[-1][1][0]) > COARSE // 2:
        pa, pb = pyramid[-1]
        pyramid.append((_pool(pa), _pool(pb)))
    (ca, cb) = pyramid[-1]
    lo, hi = _coarsest_band(len(ca[0]), len(cb[0]), band)
    path = _solve(ca, cb, lo, hi, pair_costs)
    for fa, fb in reversed(pyramid[:-1]):
        lo, hi = _band_around(path, len(fa[0]), len(fb[0]), RADIUS)
        path = _solve(fa, fb, lo, hi, pair_costs)
    return path


def _coarsest_band(n: int, m: int, band: int) -> tuple:
    """(lo, hi) of the coarsest level: every column, or ``band`` either side of the straight line."""
    if n <= COARSE:
        return np.zeros(n, np.int64), np.full(n, m - 1, np.int64)
    line = np.arange(n) * ((m - 1) / (n - 1))
    lo = np.clip(np.floor(line - band), 0, m - 1).astype(np.int64)
    return lo, np.clip(np.ceil(line + band), 0, m - 1).astype(np.int64)


def _check_reachable(n: int, m: int) -> None:
    if n < 2 or m < 2:
        raise ValueError("time warping needs at least two rows in each sequence")
    if m - 1 > SLOPE_MAX * (n - 1) or n - 1 > SLOPE_MAX * (m - 1):
        raise InputError(f"the clips' lengths differ more than {SLOPE_MAX:g} times ({n} and {m} samples): "
                         "the time warp's slope is limited to 1/3..3: blend them frame by frame (--timewarp none)")


def _pool(seq: tuple) -> tuple:
    """The sequence at half the rate: rows averaged in pairs (an odd last row kept)."""
    return tuple(_pool_rows(x) for x in seq)


def _pool_rows(x: np.ndarray) -> np.ndarray:
    n = len(x) // 2 * 2
    pooled = 0.5 * (x[0:n:2] + x[1:n:2])
    return np.concatenate([pooled, x[n:]], axis=0) if n < len(x) else pooled


def _band_around(path: tuple, n: int, m: int, radius: int) -> tuple:
    """(lo, hi) inclusive columns per row of the finer level: the coarse path's cells doubled,
    rows its long steps skip filled from their neighbours, widened by ``radius``."""
    pi, pj = path
    lo, hi = np.full(n, m, np.int64), np.full(n, -1, np.int64)
    for d in (0, 1):
        rows = 2 * pi + d
        keep = rows < n
        np.minimum.at(lo, rows[keep], 2 * pj[keep])
        np.maximum.at(hi, rows[keep], 2 * pj[keep] + 1)
    hi = np.maximum.accumulate(hi)
    lo = np.minimum.accumulate(lo[::-1])[::-1]
    return np.clip(lo - radius, 0, m - 1), np.clip(hi + radius, 0, m - 1)


def _solve(a: tuple, b: tuple, lo: np.ndarray, hi: np.ndarray, pair_costs: PairCosts) -> tuple:
    """The cheapest path inside the band lo..hi (inclusive, per row of ``a``)."""
    m = len(b[0])
    width = int((hi - lo).max()) + 1
    cost = _band_costs(a, b, lo, hi, width, pair_costs)
    total, pointer = _dynamic_programme(cost, lo)
    last = m - 1 - lo[-1]
    if not (0 <= last < width and np.isfinite(total[-1, last])):
        raise InputError("the time warp found no path with slopes between 1/3 and 3 between the clips "
                         "(their lengths are too different): blend them frame by frame (--timewarp none)")
    return _backtrack(pointer, lo, m)


def _band_costs(a: tuple, b: tuple, lo: np.ndarray, hi: np.ndarray, width: int,
                pair_costs: PairCosts) -> np.ndarray:
    """(n, width) distances of the band's cells (column lo[i] + c of row i); inf outside the band."""
    (fa, wa), fb = a, b[0]
    n, m = len(fa), len(fb)
    cols = lo[:, None] + np.arange(width)
    out = np.full((n, width), np.inf)
    for r0 in range(0, n, CHUNK):
        r1 = min(n, r0 + CHUNK)
        c0, c1 = int(lo[r0:r1].min()), int(min(m - 1, hi[r0:r1].max())) + 1
        block = pair_costs(fa[r0:r1], wa[r0:r1], fb[c0:c1])
        inside = cols[r0:r1] <= hi[r0:r1, None]
        picked = np.take_along_axis(block, np.clip(cols[r0:r1] - c0, 0, c1 - c0 - 1), axis=1)
        out[r0:r1] = np.where(inside, picked, np.inf)
    return out


def _dynamic_programme(cost: np.ndarray, lo: np.ndarray) -> tuple:
    """(totals, pointers), both (n, width): the cheapest path cost to every cell from (0, 0) and the
    step (index into STEPS) that reaches it."""
    n, width = cost.shape
    total = np.full(n * width + 1, np.inf)          # the last cell: an unreachable source
    pointer = np.zeros((n, width), np.int8)
    if lo[0] == 0:
        total[0] = cost[0, 0]
    columns = np.arange(width)
    for r0 in range(1, n, CHUNK):   # the sources a few rows at a time: a long clip's would be hundreds of MB
        sources = _step_sources(lo, width, r0, min(n, r0 + CHUNK))
        for i in range(r0, min(n, r0 + CHUNK)):
            candidates = total[sources[i - r0]]          # (steps, width)
            step = candidates.argmin(axis=0)
            total[i * width:(i + 1) * width] = candidates[step, columns] + cost[i] * STEP_WEIGHT[step]
            pointer[i] = step
    return total[:-1].reshape(n, width), pointer


def _step_sources(lo: np.ndarray, width: int, r0: int, r1: int) -> np.ndarray:
    """(r1 - r0, steps, width) flat indices of the cell each step comes from, for rows r0..r1 - 1
    (len(lo) * width: none)."""
    n = len(lo)
    rows = np.arange(r0, r1)[:, None, None] - STEPS[None, :, 0, None]
    cols = (lo[r0:r1, None, None] + np.arange(width)[None, None, :]) - STEPS[None, :, 1, None]
    safe_rows = np.clip(rows, 0, n - 1)
    within = cols - lo[safe_rows]
    ok = (rows >= 0) & (within >= 0) & (within < width)
    return np.where(ok, safe_rows * width + within, n * width)


def _backtrack(pointer: np.ndarray, lo: np.ndarray, m: int) -> tuple:
    i, j = len(pointer) - 1, m - 1
    pi, pj = [i], [j]
    steps, rows, first = STEPS.tolist(), pointer.tolist(), lo.tolist()     # Python numbers: one step per row
    while i > 0:
        di, dj = steps[rows[i][j - first[i]]]
        i, j = i - di, j - dj
        pi.append(i)
        pj.append(j)
    return np.array(pi[::-1], np.int64), np.array(pj[::-1], np.int64)


# --------------------------------------------------------------------------- from a path to a time map

def frame_map(path: tuple, grid_a: np.ndarray, grid_b: np.ndarray, n_a: int, n_b: int,
              smoothing: int) -> np.ndarray:
    """(n_a,) fractional frame of B for every frame of A: the grid path (grid points at frames
    ``grid_a`` and ``grid_b``) as a line through its cells, smoothed over ``smoothing`` frames either
    side, its slope kept in [SLOPE_MIN, SLOPE_MAX] and its ends on both clips' ends."""
    pi, pj = path
    x = np.interp(np.arange(n_a, dtype=float), grid_a[pi], grid_b[pj])
    x = _smooth(x, max(1, smoothing))
    x[0], x[-1] = 0.0, float(n_b - 1)
    return limit_slopes(x)


def _smooth(x: np.ndarray, half: int) -> np.ndarray:
    """Two passes of a box filter of 2 * half + 1 samples; the ends padded by point reflection, so a
    line stays that line and the ends stay where they are. Averaging slopes keeps them in range."""
    if len(x) < 3:
        return x
    half = min(half, len(x) - 1)
    kernel = np.full(2 * half + 1, 1.0 / (2 * half + 1))
    for _ in range(2):
        padded = np.concatenate([2 * x[0] - x[half:0:-1], x, 2 * x[-1] - x[-2:-half - 2:-1]])
        x = np.convolve(padded, kernel, mode="valid")
    return x


def limit_slopes(x: np.ndarray, low: float = SLOPE_MIN, high: float = SLOPE_MAX) -> np.ndarray:
    """``x`` with every step clipped to [low, high] and shifted by one constant so the end stays
    where it is (found by bisection: the clipped sum grows with the shift)."""
    d = np.diff(x)
    if not len(d) or (d.min() >= low and d.max() <= high):
        return x
    total = float(x[-1] - x[0])
    lo_shift, hi_shift = low - d.max(), high - d.min()
    for _ in range(100):
        mid = 0.5 * (lo_shift + hi_shift)
        if np.clip(d + mid, low, high).sum() < total:
            lo_shift = mid
        else:
            hi_shift = mid
    steps = np.clip(d + 0.5 * (lo_shift + hi_shift), low, high)
    return x[0] + np.concatenate([[0.0], np.cumsum(steps)])

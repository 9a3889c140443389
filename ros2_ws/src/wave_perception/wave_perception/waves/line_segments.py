"""Compiled stages of the wave-line detector: the disparity edge map, the refit of Hough segments
to edge pixels, collinear merge and growth, the disparity read under a line and the crest's height
in front of it.  Plain numba, no OpenCV and no ROS.

Points are edge-pixel positions (N x 2, float64, columns u and v in px) sorted by v, as
``np.nonzero`` of an edge map returns them.  A segment is a row of ``SEG_FIELDS`` floats plus the
ascending indices (into the points) of the edge pixels it was fitted to.

Why compiled: a rendered sea frame gives tens of Hough segments and hundreds of merge attempts,
each a small fit; in numpy the per-call overhead dominated (docs/waves.md#compiled-stages).
"""

from __future__ import annotations

import math

import numpy as np

from wave_perception.jit import njit_cached

# columns of a segment row
P0U, P0V, P1U, P1V, COVERAGE, LENGTH, DIRU, DIRV, ANGLE = range(9)
SEG_FIELDS = 9


@njit_cached
def _tls_core(q, sel, m):
    """Centroid (cx, cy) and unit direction (dx, dy) of the total-least-squares line through the
    points q[sel[:m]] (px): the principal axis of the 2x2 scatter matrix, in closed form."""
    cx = 0.0
    cy = 0.0
    for j in range(m):
        cx += q[sel[j], 0]
        cy += q[sel[j], 1]
    cx /= m
    cy /= m
    sxx = 0.0
    syy = 0.0
    sxy = 0.0
    for j in range(m):
        rx = q[sel[j], 0] - cx
        ry = q[sel[j], 1] - cy
        sxx += rx * rx
        syy += ry * ry
        sxy += rx * ry
    a = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    return cx, cy, math.cos(a), math.sin(a)


@njit_cached
def _sorted_positions(t):
    """np.sort(t) for finite float64 positions along a line (px): pixels spread along it a few per
    px, so one bucket pass (1 px buckets, wider for sparse points) and an insertion sort inside
    the buckets beat a comparison sort (and compile much faster than np.sort)."""
    n = t.size
    out = np.empty(n)
    if n == 0:
        return out
    lo, hi = t.min(), t.max()
    width = max(1.0, (hi - lo) / (2.0 * n))
    n_buckets = int((hi - lo) / width) + 1
    start = np.zeros(n_buckets + 1, np.int64)
    for i in range(n):
        start[int((t[i] - lo) / width) + 1] += 1
    for b in range(n_buckets):
        start[b + 1] += start[b]
    for i in range(n):
        b = int((t[i] - lo) / width)
        out[start[b]] = t[i]
        start[b] += 1
    for i in range(1, n):  # only values within one bucket are out of order
        x = out[i]
        j = i - 1
        while j >= 0 and out[j] > x:
            out[j + 1] = out[j]
            j -= 1
        out[j + 1] = x
    return out


@njit_cached
def _fit_core(q, max_gap, min_length, use_anchor, ax, ay):
    """TLS line through the points q (N x 2, px), cut to its longest gap-limited run of points
    (or, with use_anchor, the run nearest to (ax, ay)) and refitted to that run:
    (ok, p0u, p0v, p1u, p1v, coverage, positions in q of the kept run, ascending)."""
    n = q.shape[0]
    cx, cy, dx, dy = _tls_core(q, np.arange(n), n)
    t = np.empty(n)
    for i in range(n):
        t[i] = (q[i, 0] - cx) * dx + (q[i, 1] - cy) * dy
    ts = _sorted_positions(t)  # a run is a range of sorted positions: the values alone find it
    ta = (ax - cx) * dx + (ay - cy) * dy
    best, best_lo, best_hi, lo = -1.0, 0, 0, 0
    for j in range(1, n + 1):
        if j == n or ts[j] - ts[j - 1] > max_gap:  # a run of points ends at j - 1
            hi = j - 1
            if use_anchor:  # the run nearest to the anchor (first of equals)
                score = max(ts[lo] - ta, 0.0) + max(ta - ts[hi], 0.0)
                if best < 0.0 or score < best:
                    best, best_lo, best_hi = score, lo, hi
            else:  # the longest run (first of equals)
                score = ts[hi] - ts[lo]
                if score > best:
                    best, best_lo, best_hi = score, lo, hi
            lo = j
    if ts[best_hi] - ts[best_lo] < min_length:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, np.empty(0, np.int64)
    t_lo, t_hi = ts[best_lo], ts[best_hi]
    keep = np.empty(best_hi - best_lo + 1, np.int64)
    m = 0
    for i in range(n):
        if t_lo <= t[i] <= t_hi:
            keep[m] = i
            m += 1
    if m != n:  # refit on the kept run only
        cx, cy, dx, dy = _tls_core(q, keep, m)
    tk = np.empty(m)
    for j in range(m):
        tk[j] = (q[keep[j], 0] - cx) * dx + (q[keep[j], 1] - cy) * dy
    t0, t1 = tk.min(), tk.max()
    p0x, p0y, p1x, p1y = cx + t0 * dx, cy + t0 * dy, cx + t1 * dx, cy + t1 * dy
    if p0x > p1x:  # endpoints ordered by u for a stable output
        p0x, p0y, p1x, p1y = p1x, p1y, p0x, p0y
    length = max(t1 - t0, 1e-9)
    # distinct positions along the line (1 px bins) over the length = fraction of line supported
    seen = np.zeros(int(np.rint(t1 - t0)) + 2, np.bool_)
    count = 0
    for j in range(m):
        b = int(np.rint(tk[j] - t0))
        if not seen[b]:
            seen[b] = True
            count += 1
    return True, p0x, p0y, p1x, p1y, min(1.0, count / (length + 1.0)), keep


@njit_cached
def _fit(pts, idx, max_gap, min_length, use_anchor, ax, ay):
    """Segment fitted to pts[idx] (idx ascending; see :func:`_fit_core`): (ok, row, ascending
    point indices)."""
    row = np.zeros(SEG_FIELDS)
    if idx.size < 2:
        return False, row, np.empty(0, np.int64)
    q = np.empty((idx.size, 2))
    for j in range(idx.size):
        q[j, 0] = pts[idx[j], 0]
        q[j, 1] = pts[idx[j], 1]
    ok, p0x, p0y, p1x, p1y, coverage, keep = _fit_core(q, max_gap, min_length, use_anchor, ax, ay)
    if not ok:
        return False, row, np.empty(0, np.int64)
    du, dv = p1x - p0x, p1y - p0y
    length = math.hypot(du, dv)
    norm = max(length, 1e-12)
    row[P0U], row[P0V], row[P1U], row[P1V] = p0x, p0y, p1x, p1y
    row[COVERAGE], row[LENGTH] = coverage, length
    row[DIRU], row[DIRV], row[ANGLE] = du / norm, dv / norm, math.atan2(dv, du)
    return True, row, idx[keep]


@njit_cached
def _inliers(pts, p0u, p0v, p1u, p1v, band, extend):
    """Indices (ascending) of pts within band px of the line p0-p1 and within its extent
    (+ extend px).  pts sorted by v: only the rows the segment can reach are examined."""
    du, dv = p1u - p0u, p1v - p0v
    length = max(math.hypot(du, dv), 1e-9)
    du /= length
    dv /= length
    reach = band + extend
    v = pts[:, 1]
    lo = np.searchsorted(v, min(p0v, p1v) - reach, side='left')
    hi = np.searchsorted(v, max(p0v, p1v) + reach, side='right')
    out = np.empty(max(hi - lo, 0), np.int64)
    k = 0
    for i in range(lo, hi):
        ru, rv = pts[i, 0] - p0u, pts[i, 1] - p0v
        t = ru * du + rv * dv
        nrm = ru * -dv + rv * du
        if abs(nrm) <= band and t >= -extend and t <= length + extend:
            out[k] = i
            k += 1
    return out[:k]


@njit_cached
def _union(a, b):
    """Sorted union of two sorted index arrays."""
    out = np.empty(a.size + b.size, np.int64)
    i = j = k = 0
    while i < a.size or j < b.size:
        if j >= b.size or (i < a.size and a[i] < b[j]):
            x = a[i]
            i += 1
        elif i >= a.size or b[j] < a[i]:
            x = b[j]
            j += 1
        else:
            x = a[i]
            i += 1
            j += 1
        out[k] = x
        k += 1
    return out[:k]


@njit_cached
def _mergeable(m, s, merge_theta, merge_rho, merge_gap):
    """Segment rows m and s are collinear within the angle (rad), perpendicular (px) and
    along-line gap (px) tolerances, measured in m's frame."""
    ang = abs((s[ANGLE] - m[ANGLE] + math.pi / 2) % math.pi - math.pi / 2)
    if ang > merge_theta:
        return False
    du, dv = m[DIRU], m[DIRV]
    a_u, a_v = s[P0U] - m[P0U], s[P0V] - m[P0V]
    b_u, b_v = s[P1U] - m[P0U], s[P1V] - m[P0V]
    if max(abs(a_u * -dv + a_v * du), abs(b_u * -dv + b_v * du)) > merge_rho:
        return False
    ta = a_u * du + a_v * dv
    tb = b_u * du + b_v * dv
    return max(min(ta, tb) - m[LENGTH], -max(ta, tb), 0.0) <= merge_gap


@njit_cached
def _by_length(rows, idxs, uids):
    """Segments sorted by decreasing length, ties in their current order."""
    n = len(rows)
    order = np.arange(n)
    for i in range(1, n):  # insertion sort: stable, and n is a few tens
        k = order[i]
        j = i - 1
        while j >= 0 and rows[order[j]][LENGTH] < rows[k][LENGTH]:
            order[j + 1] = order[j]
            j -= 1
        order[j + 1] = k
    return [rows[i] for i in order], [idxs[i] for i in order], [uids[i] for i in order]


@njit_cached
def _merge(pts, rows, idxs, max_gap, min_length, merge_theta, merge_rho, merge_gap):
    """Greedy merge of collinear segments, longest first, repeated until nothing changes (a merge
    can bring a segment within reach of one examined earlier).  Gaps up to merge_gap px are
    bridged: crests are partly hidden by nearer ones."""
    uids = [k for k in range(len(rows))]  # noqa: C416 (numba types a comprehension, not list(range))
    next_uid = len(rows)
    refused = {(-1, -1)}  # (kept id, candidate id) whose refit was refused; seeded to type the set
    rows, idxs, uids = _by_length(rows, idxs, uids)
    gap = max(merge_gap, max_gap)
    changed = True
    while changed:
        changed = False
        out_rows = [rows[0] for _ in range(0)]
        out_idxs = [idxs[0] for _ in range(0)]
        out_uids = [0 for _ in range(0)]
        for k in range(len(rows)):
            s = rows[k]
            merged = False
            for i in range(len(out_rows)):
                m = out_rows[i]
                if (out_uids[i], uids[k]) in refused or not _mergeable(m, s, merge_theta, merge_rho, merge_gap):
                    continue
                ok, f, fidx = _fit(pts, _union(out_idxs[i], idxs[k]), gap, min_length, False, 0.0, 0.0)
                if ok and f[LENGTH] >= m[LENGTH]:
                    out_rows[i] = f
                    out_idxs[i] = fidx
                    out_uids[i] = next_uid
                    next_uid += 1
                    changed = True
                    merged = True
                    break
                refused.add((out_uids[i], uids[k]))
            if not merged:
                out_rows.append(s)
                out_idxs.append(idxs[k])
                out_uids.append(uids[k])
        rows, idxs, uids = _by_length(out_rows, out_idxs, out_uids)
    return rows, idxs


@njit_cached
def _grow(pts, rows, idxs, band, max_gap, min_length):
    """Each segment extended along its line over the run of edge pixels it lies in (the
    probabilistic Hough leaves the ends of long lines to votes it no longer has)."""
    reach = 0.0
    if pts.shape[0]:
        reach = (pts[:, 0].max() - pts[:, 0].min()) + (pts[:, 1].max() - pts[:, 1].min())
    for k in range(len(rows)):
        s = rows[k]
        idx = _inliers(pts, s[P0U], s[P0V], s[P1U], s[P1V], band, reach)
        ok, f, fidx = _fit(pts, idx, max_gap, min_length, True, 0.5 * (s[P0U] + s[P1U]), 0.5 * (s[P0V] + s[P1V]))
        if ok and f[LENGTH] > s[LENGTH] + 0.5:
            rows[k] = f
            idxs[k] = fidx
    return rows, idxs


@njit_cached
def _stack(rows):
    """The segment rows as one (M x SEG_FIELDS) array."""
    out = np.empty((len(rows), SEG_FIELDS))
    for i in range(len(rows)):
        out[i] = rows[i]
    return out


@njit_cached
def _merge_grow_merge(pts, rows, idxs, band, max_gap, min_length, merge_theta, merge_rho, merge_gap):
    """Merge, grow, merge again (grown segments may now overlap); the rows, longest first
    (none for no segments)."""
    if len(rows) == 0:
        return np.zeros((0, SEG_FIELDS))
    rows, idxs = _merge(pts, rows, idxs, max_gap, min_length, merge_theta, merge_rho, merge_gap)
    rows, idxs = _grow(pts, rows, idxs, band, max_gap, min_length)
    rows, idxs = _merge(pts, rows, idxs, max_gap, min_length, merge_theta, merge_rho, merge_gap)
    return _stack(rows)


@njit_cached
def segments_from_probabilistic(pts, raw, band, max_gap, min_length, merge_theta, merge_rho, merge_gap):
    """Crest segments (M x SEG_FIELDS, longest first) from probabilistic-Hough segments raw
    (K x 4: u1, v1, u2, v2 in the points' coordinates): each refitted to the edge pixels within
    band px of it, then merged, grown and merged again.  Angles in rad, lengths in px."""
    rows = [np.zeros(SEG_FIELDS) for _ in range(0)]
    idxs = [np.zeros(0, np.int64) for _ in range(0)]
    for k in range(raw.shape[0]):
        idx = _inliers(pts, raw[k, 0], raw[k, 1], raw[k, 2], raw[k, 3], band, max_gap)
        ok, f, fidx = _fit(pts, idx, max_gap, min_length, False, 0.0, 0.0)
        if ok:
            rows.append(f)
            idxs.append(fidx)
    return _merge_grow_merge(pts, rows, idxs, band, max_gap, min_length, merge_theta, merge_rho, merge_gap)


@njit_cached
def segments_from_standard(pts, raw, v_shift, band, max_gap, min_length, merge_theta, merge_rho, merge_gap):
    """As :func:`segments_from_probabilistic` for standard-Hough lines raw (K x 2: rho px, theta
    rad, strongest first, found on rows v + v_shift): each takes the longest gap-limited run of the
    not yet used edge pixels within band px of it."""
    rows = [np.zeros(SEG_FIELDS) for _ in range(0)]
    idxs = [np.zeros(0, np.int64) for _ in range(0)]
    n = pts.shape[0]
    used = np.zeros(n, np.bool_)
    for k in range(raw.shape[0]):
        c, s = math.cos(raw[k, 1]), math.sin(raw[k, 1])
        idx = np.empty(n, np.int64)
        m = 0
        for i in range(n):
            if not used[i] and abs(pts[i, 0] * c + (pts[i, 1] + v_shift) * s - raw[k, 0]) <= band:
                idx[m] = i
                m += 1
        ok, f, fidx = _fit(pts, idx[:m], max_gap, min_length, False, 0.0, 0.0)
        if ok:
            used[fidx] = True
            rows.append(f)
            idxs.append(fidx)
    return _merge_grow_merge(pts, rows, idxs, band, max_gap, min_length, merge_theta, merge_rho, merge_gap)


@njit_cached
def disparity_edges(d, valid, labels, ok, below, jump_min, jump_rel, vh, over_sea_gradient):
    """Crest edge map (bool, H x W) of a disparity map d (px, float32): a valid pixel below the
    horizon (below) that lies under a qualifying hole pixel (ok[labels] of the row above), or
    whose disparity exceeds the one above by more than jump_min px and jump_rel x its own (near
    crest below, far water above; both valid).  jump_min <= 0 turns the jump cue off.
    over_sea_gradient: measure the step beyond the flat sea's own, d / (v - vh[u]) per row (a flat
    sea's disparity grows linearly from the horizon row vh; far away that growth alone exceeds
    jump_rel x d)."""
    h, w = d.shape
    edges = np.zeros((h, w), np.bool_)
    for v in range(1, h):
        for u in range(w):
            if not (valid[v, u] and below[v, u]):
                continue
            if not valid[v - 1, u]:
                edges[v, u] = ok[labels[v - 1, u]]
            elif jump_min > 0:
                step = d[v, u] - d[v - 1, u]  # a float32 difference (the map's type), compared in float64
                if over_sea_gradient and v - vh[u] > 1.0:
                    step -= d[v, u] / (v - vh[u])
                edges[v, u] = step > jump_min and step > jump_rel * d[v, u]
    return edges


@njit_cached
def elevation_ridges(d, valid, below, vh, scale, prominence, smooth_px, max_gap_px):
    """Crest ridges of a disparity map d (px, float32) that hide no water: in each column, the
    maxima of the surface elevation that stand at least ``prominence`` m above the lowest water
    on both sides (a trough nearer the camera and one beyond), bool H x W.

    Elevation up to a constant: -scale * (v - vh[u]) / d, the drop of the point below the camera
    (m; scale = f_d B cos(pitch) cos(roll) / f_y, vh the horizon row of the column), averaged over
    2 smooth_px + 1 columns of valid pixels.  Along a column, from the image bottom (near) up, the
    elevation alternates between troughs and crests that differ by at least ``prominence``: a
    crest counts once the surface has fallen ``prominence`` below it beyond, after a trough at
    least that deep in front of it.  More than ``max_gap_px`` invalid rows (a hole) end the
    sequence; only valid pixels below the horizon (below) with d > 0 take part."""
    h, w = d.shape
    z = np.full((h, w), np.nan)
    for v in range(h):
        for u in range(w):
            if valid[v, u] and below[v, u] and d[v, u] > 0:
                z[v, u] = -scale * (v - vh[u]) / d[v, u]
    zs = np.full((h, w), np.nan)
    for v in range(h):
        acc = 0.0
        n = 0
        # running sum over the window [u - smooth_px, u + smooth_px] of the valid pixels
        for u in range(min(smooth_px, w)):
            if not np.isnan(z[v, u]):
                acc += z[v, u]
                n += 1
        for u in range(w):
            a = u + smooth_px
            if a < w and not np.isnan(z[v, a]):
                acc += z[v, a]
                n += 1
            b = u - smooth_px - 1
            if b >= 0 and not np.isnan(z[v, b]):
                acc -= z[v, b]
                n -= 1
            if not np.isnan(z[v, u]) and n > 0:
                zs[v, u] = acc / n
    ridges = np.zeros((h, w), np.bool_)
    for u in range(w):
        mode = 0  # 0: no extreme yet, 1: rising from a trough (seeking a crest), -1: falling
        z_hi = -np.inf
        v_hi = -1
        z_lo = np.inf
        gap = 0
        for v in range(h - 1, -1, -1):
            c = zs[v, u]
            if np.isnan(c):
                gap += 1
                if gap > max_gap_px:
                    mode = 0
                    z_hi = -np.inf
                    z_lo = np.inf
                continue
            gap = 0
            if mode == 0:
                z_hi = max(z_hi, c)
                z_lo = min(z_lo, c)
                if c > z_lo + prominence:  # a trough lies in front: look for the crest
                    mode = 1
                    z_hi = c
                    v_hi = v
                elif c < z_hi - prominence:  # a crest without a trough in front: not counted
                    mode = -1
                    z_lo = c
            elif mode == 1:
                if c > z_hi:
                    z_hi = c
                    v_hi = v
                elif c < z_hi - prominence:
                    ridges[v_hi, u] = True
                    mode = -1
                    z_lo = c
            else:
                if c < z_lo:
                    z_lo = c
                elif c > z_lo + prominence:
                    mode = 1
                    z_hi = c
                    v_hi = v
    return ridges


@njit_cached
def _affine_fit(a, y, use):
    """Least-squares coefficients of y ~ a (k x 3, first column 1) over the rows where use is
    True, by a Cholesky factorisation of the normal equations.  A coefficient the rows cannot fix
    (its column, beyond what the earlier columns explain, spreads by less than 0.5 px rms over
    those rows) is 0: no extrapolation along a direction the samples do not span."""
    m = np.zeros((3, 3))
    r = np.zeros(3)
    for k in range(y.size):
        if use[k]:
            for i in range(3):
                r[i] += a[k, i] * y[k]
                for j in range(3):
                    m[i, j] += a[k, i] * a[k, j]
    chol = np.zeros((3, 3))
    kept = np.zeros(3, np.bool_)
    for j in range(3):
        rest = m[j, j]
        for q in range(j):
            rest -= chol[j, q] ** 2
        # column 0 (ones) needs a sample; the others a spread of >= 0.5 px (rms) beyond what the
        # earlier columns explain (one sampled row is not enough to fit a slope along v)
        if not (m[j, j] > 0 and (j == 0 or rest > 0.25 * m[0, 0])):
            continue  # chol's column j stays 0
        kept[j] = True
        chol[j, j] = math.sqrt(rest)
        for i in range(j + 1, 3):
            acc = m[i, j]
            for q in range(j):
                acc -= chol[i, q] * chol[j, q]
            chol[i, j] = acc / chol[j, j]
    z = np.zeros(3)
    for i in range(3):  # chol z = r
        if kept[i]:
            acc = r[i]
            for q in range(i):
                acc -= chol[i, q] * z[q]
            z[i] = acc / chol[i, i]
    x = np.zeros(3)
    for i in range(2, -1, -1):  # chol^T x = z
        if kept[i]:
            acc = z[i]
            for q in range(i + 1, 3):
                acc -= chol[q, i] * x[q]
            x[i] = acc / chol[i, i]
    return x


@njit_cached
def _residuals(a, y, coef):
    """y - a @ coef for a (k x 3) (a loop: numba's matrix product needs BLAS bindings that take
    seconds to compile)."""
    out = np.empty(y.size)
    for k in range(y.size):
        out[k] = y[k] - (a[k, 0] * coef[0] + a[k, 1] * coef[1] + a[k, 2] * coef[2])
    return out


@njit_cached
def _median(x):
    """np.median of a non-empty float64 array."""
    xs = _sorted_positions(x)
    n = xs.size
    return 0.5 * (xs[(n - 1) // 2] + xs[n // 2])


@njit_cached
def _pixel_on_line(p0u, p0v, p1u, p1v, t, off, w, h):
    """(column, row) of the pixel nearest the point at fraction t from p0 to p1, moved off px
    down the image (negative: up), clamped to a w x h image."""
    ui = min(max(int(np.rint(p0u + t * (p1u - p0u))), 0), w - 1)
    vi = min(max(int(np.rint(p0v + t * (p1v - p0v) + off)), 0), h - 1)
    return ui, vi


@njit_cached
def disparity_at_line(dmap, p0u, p0v, p1u, p1v, off0, off1, min_samples, read_off):
    """Disparity (px) under the line p0-p1, from the valid disparity sampled off0..off1 px below
    it (16 x 3 samples): an affine fit d = a + b (u - um) + c (v - vm) (a plane's disparity is
    affine in u, v) with one pass of 3-MAD outlier rejection, read read_off px below the
    midpoint (um, vm).  (ok, disparity, residual std; 0 with fewer than 3 residuals)."""
    h, w = dmap.shape
    um, vm = 0.5 * (p0u + p1u), 0.5 * (p0v + p1v)
    n_along, n_off = 16, 3
    a = np.empty((n_along * n_off, 3))
    y = np.empty(n_along * n_off)
    k = 0
    for i in range(n_off):
        off = off0 + (off1 - off0) * i / (n_off - 1)
        for j in range(n_along):
            ui, vi = _pixel_on_line(p0u, p0v, p1u, p1v, j / (n_along - 1), off, w, h)
            dv = dmap[vi, ui]
            if np.isfinite(dv) and dv > 0:
                a[k, 0], a[k, 1], a[k, 2] = 1.0, ui - um, vi - vm
                y[k] = dv
                k += 1
    if k < min_samples:
        return False, 0.0, 0.0
    a, y = a[:k], y[:k]
    use = np.ones(k, np.bool_)
    coef = _affine_fit(a, y, use)
    res = np.abs(_residuals(a, y, coef))
    mad = 1.4826 * _median(res)
    inl = res <= max(3.0 * mad, 1e-6)
    if inl.sum() >= min_samples:
        use = inl
        coef = _affine_fit(a, y, use)
    res = _residuals(a, y, coef)[use]
    return True, coef[0] + coef[2] * read_off, np.std(res) if res.size > 2 else 0.0


@njit_cached
def hole_area_behind(labels, areas, ok, p0u, p0v, p1u, p1v):
    """Area (px^2) of the qualifying hole (ok[labels]) found most often 1-3 px above (behind)
    the line p0-p1, sampled at 24 points along it; 0 if none."""
    h, w = labels.shape
    n_along = 24
    found = np.empty(n_along * 3, np.int64)
    k = 0
    for i in range(3):
        for j in range(n_along):
            ui, vi = _pixel_on_line(p0u, p0v, p1u, p1v, j / (n_along - 1), -1.0 - i, w, h)
            lab = labels[vi, ui]
            if ok[lab]:
                found[k] = lab
                k += 1
    if k == 0:
        return 0.0
    found = np.sort(found[:k])  # (integers: np.sort of int64 compiles quickly)
    best, best_n, run = found[0], 0, 0
    for i in range(k):  # the most frequent label, the smallest of equals
        run = run + 1 if i > 0 and found[i] == found[i - 1] else 1
        if run > best_n:
            best, best_n = found[i], run
    return float(areas[best])


@njit_cached
def crest_height(dmap, p0u, p0v, p1u, p1v, rot, fx, fy, cx, cy, fb, cam_h, line_range, window_m, n_rows, top_rows):
    """Trough-to-crest height (m) of the crest on the line p0-p1, from the disparity in front of
    (below) it.

    Along 24 points of the line, every valid pixel of the n_rows rows from the first one below the
    line down is triangulated (Z = fb / d, optical ray ((u - cx)/fx, (v - cy)/fy, 1) rotated by
    rot, optical -> levelled FLU) to its elevation cam_h + z (m, above the plane cam_h below the
    camera) and horizontal range.  Row by row (k rows below the line) the medians over the points
    form a profile across the crest; it needs a third of the points valid.  Height = the highest
    of its first top_rows rows (the crest top) minus its lowest later row whose mean range is at
    least line_range - window_m (the trough in front).  The medians along the line keep the
    matcher's noise from deepening the trough.  A trough beyond the view or hidden leaves the part
    of the face in view: a lower bound.  (ok, height m); not ok without a crest row and two rows in
    front of it (far away the window spans a few rows only).
    """
    h, w = dmap.shape
    n_along = 24
    elev = np.empty((n_rows, n_along))
    rng_sum = np.zeros(n_rows)  # m, the rows' summed horizontal ranges (their mean picks the rows)
    cnt = np.zeros(n_rows, np.int64)
    for j in range(n_along):
        t = j / (n_along - 1)
        for k in range(n_rows):
            if p0v + t * (p1v - p0v) + 0.5 + k > h - 0.5:
                break  # below the image
            # the first row strictly below the line (1e-6: rint rounds half to even, so a line on a
            # pixel row would start on it or the next one by parity)
            ui, vi = _pixel_on_line(p0u, p0v, p1u, p1v, t, 0.5 + 1e-6 + k, w, h)
            dv = dmap[vi, ui]
            if not (np.isfinite(dv) and dv > 0):
                continue
            z = fb / dv
            rx, ry = (ui - cx) / fx, (vi - cy) / fy
            px = z * (rot[0, 0] * rx + rot[0, 1] * ry + rot[0, 2])
            py = z * (rot[1, 0] * rx + rot[1, 1] * ry + rot[1, 2])
            pz = z * (rot[2, 0] * rx + rot[2, 1] * ry + rot[2, 2])
            elev[k, cnt[k]] = cam_h + pz
            rng_sum[k] += math.hypot(px, py)
            cnt[k] += 1
    need = max(3, n_along // 3)
    crest = -np.inf
    trough = np.inf
    n_front = 0
    for k in range(n_rows):
        if cnt[k] < need:
            continue
        e = _median(elev[k, : cnt[k]])
        if k < top_rows:
            crest = max(crest, e)
        elif rng_sum[k] / cnt[k] >= line_range - window_m:
            trough = min(trough, e)
            n_front += 1
    if not (np.isfinite(crest) and n_front >= 2):
        return False, 0.0
    return True, max(crest - trough, 0.0)

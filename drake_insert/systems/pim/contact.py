"""PIM with contact feedback and a give-up from the posterior.

Each failed attempt brings, besides "failed", the averaged wrench of the collision; its
centre of pressure says which pins' tips landed on the board (cell/contact_observation.py).
The posterior is one resample-move sequential Monte Carlo population whose target is a
prior tilted towards non-insertable hypotheses (pin defects that no pose fits: 2-3 % of
the prior in the paper regime, a fixed share of the samples here, so they stay
represented) times the likelihood of every failure so far (the failed pose infeasible,
and the CoP's density given the pins that touch there). Importance weights undo the tilt:

    P(insertable | history) = n_I pi_I / q_I / (n_I pi_I / q_I + n_N pi_N / q_N),

with the class priors pi estimated once from prior draws. PIM gives up when the Bayes factor
B = P(I | h) pi_N / (P(N | h) pi_I) falls below `give_up_bayes_factor`: on an insertable
task 1/B is a martingale, so B < L happens with probability <= L (Ville's inequality)
whatever delta, Sigma, the defect model or the share of insertable tasks are (for the
exact B; the sampled one errs low, docs/PIM.md). The search maximizes P(success at x |
insertable) over the insertable samples, exactly as PimPolicy does over its samples.

With yaw (pim.sigma_yaw_rad > 0) the samples are (e, phi, d) and the poses (x, y, theta),
as in posterior.py; a failure's likelihood uses the turned pins and holes. The class is
InsertableMaskWithYaw(d): some (x, y, theta) fits. At theta = phi the tip errors are
R(phi) d_k - e, so a sample whose discs about d_k intersect (InsertableMask) is
insertable; the others are tested at the other turns (a pattern of bends can mimic a
turn: on DIP-40 tasks with p_bend 0.027, 2.1 % of the turn-insertable ones fit only so,
docs/PARTS.md).
"""

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from drake_insert.cell.components import (
    BoardSpec,
    ComponentSpec,
    DefectModel,
    UniformTolerance,
    is_insertable_with_yaw,
    rotate_xy,
)
from drake_insert.cell.contact_observation import (
    AcceptObservation,
    AveragedWrench,
    ComponentLeverArm_m,
    ContactModelConfig,
    ContactObservation,
    CopNoiseStd_m,
    FirstContacts,
    TipHeights_m,
)
from drake_insert.systems.pim.api import Proposal
from drake_insert.systems.pim.config import PimConfig
from drake_insert.systems.pim.posterior import TolerancePosterior
from drake_insert.systems.pim.search import PimPolicy, PoseProposal


def InsertableMask(pin_offsets_m: np.ndarray, delta_m: float | np.ndarray, bent: np.ndarray | None = None) -> np.ndarray:
    """(N,) whether some pose fits every pin of each sample (N, K, 2) of pin offsets d:
    the discs of radius delta (or delta_k, (K,)) about the points d_k (straight pins all at
    0) intersect. A non-empty intersection of discs contains a disc centre or a pairwise
    intersection point of two circles, so those candidates are tested against every disc
    (vectorized). `bent` (N, K): which pins are bent (d_k != 0), when the caller has it."""
    uniform = delta_m if isinstance(delta_m, float) else UniformTolerance(delta_m)
    if uniform is None:
        return _InsertableMaskPerPin(np.asarray(pin_offsets_m, float), np.asarray(delta_m, float))
    delta_m = uniform
    d = np.asarray(pin_offsets_m, float)
    n, k = d.shape[:2]
    out = np.ones(n, dtype=bool)
    if k <= 1 or n == 0:  # one pin always fits
        return out
    if bent is None:
        bent = (d[..., 0] != 0.0) | (d[..., 1] != 0.0)
    nb = bent.sum(axis=1)
    # One bent pin (and a straight one): the two points are rho apart (no bent pin: 0 fits).
    one = (nb == 1).nonzero()[0]
    if len(one):
        x, y = d[one, bent[one].argmax(axis=1)].T
        out[one] = np.sqrt(x * x + y * y) <= 2.0 * delta_m + 1e-15  # _Norm2
    # Two bent pins and a straight one (the common case): the points 0, a, b fit in a
    # circle of radius delta iff the smallest enclosing circle of the triangle does: half
    # the longest side if the triangle is not acute, else its circumradius.
    many_mask = nb >= 2 if k == 2 else nb >= 3
    if k > 2:
        two = (nb == 2).nonzero()[0]
        if len(two):
            b2 = bent[two]
            a = d[two, b2.argmax(axis=1)]  # the first bent pin, then the second
            b = d[two, k - 1 - b2[:, ::-1].argmax(axis=1)]
            out[two] = _TriangleEnclosingRadiusAt0(a, b) <= delta_m * (1.0 + 1e-9) + 1e-15
    many = many_mask.nonzero()[0]
    if len(many) == 0:
        return out
    # Samples with the same number of bent pins together: each group tests only its own
    # bent pins and one straight pin (more straight pins repeat the point 0), in chunks of
    # bounded memory (a 40-pin part has up to ~15 bent pins, 210 pairs).
    m_of = np.minimum(k, nb[many] + 1)
    top = int(m_of.max())
    if len(many) * top**3 <= INSERTABLE_MASK_MERGE_POINTS:
        # Few samples: one group of the most points, the others' lists padded with more
        # straight pins (repeats of the point 0 add no disc, no candidate and no distance
        # that is not already there), so every answer is the group's.
        out[many] = _DiscsShareAPoint(d[many], bent[many], top, delta_m)
        return out
    for m in np.unique(m_of):
        rows = many[m_of == m]
        chunks = max(1, math.ceil(len(rows) * 2 * m**3 / INSERTABLE_MASK_CHUNK_POINTS))
        for chunk in np.array_split(rows, chunks) if chunks > 1 else [rows]:
            out[chunk] = _DiscsShareAPoint(d[chunk], bent[chunk], int(m), delta_m)
    return out


def _Norm2(v: np.ndarray) -> np.ndarray:
    """(...) |v| of vectors (..., 2): np.linalg.norm(v, axis=-1) to the last bit, in fewer calls."""
    x, y = v[..., 0], v[..., 1]
    norm: np.ndarray = np.sqrt(x * x + y * y)
    return norm


def _GuideCdf(guide: np.ndarray) -> np.ndarray:
    """The cumulative distribution of the guided move's pin, j ~ guide: rng.choice(K,
    p=guide)'s draws by searchsorted, without its checks of p."""
    cdf = np.cumsum(guide)
    cdf /= cdf[-1]
    return cdf


def _AtLeastTwo(rows: np.ndarray) -> np.ndarray:
    """rows, with its one row twice when there is only one (see ContactPosterior._log_lik)."""
    return np.repeat(rows, 2) if len(rows) == 1 else rows


def _AnyAlongLast(flags: np.ndarray) -> np.ndarray:
    """flags.any(axis=-1) for contiguous booleans (..., K): with K of 2, 4 or 8 as one
    integer per row, with K a multiple of 8 as K / 8 integers OR-ed (numpy's reductions
    over a short last axis are slow)."""
    k = flags.shape[-1]
    if not flags.flags.c_contiguous or (k not in (2, 4) and k % 8 != 0) or k == 0:
        return cast(np.ndarray, flags.any(axis=-1))
    words = flags.view(f"u{min(k, 8)}")
    any_set = words[..., 0].copy()
    for i in range(1, words.shape[-1]):
        any_set |= words[..., i]
    nonzero: np.ndarray = any_set != 0
    return nonzero


INSERTABLE_MASK_CHUNK_POINTS = 4_000_000  # candidate-pin distances per vectorized chunk
INSERTABLE_MASK_MERGE_POINTS = 100_000  # below this (samples x points³), one group for all


def InsertableMaskWithYaw(
    pin_offsets_m: np.ndarray,
    delta_m: float | np.ndarray,
    nominal_pin_xy_m: np.ndarray,
    resolution_m: float = 1e-6,
) -> np.ndarray:
    """(N,) whether some pose (x, y, theta) fits every pin of each sample (N, K, 2) of pin
    offsets d, the socket free to turn (a model with yaw): InsertableMask (a fit at
    theta = phi, where the tip errors are R(phi) d_k - e), and for the samples it calls
    non-insertable the turn test of components.is_insertable_with_yaw (the board error
    drops out: at theta = phi + alpha the tip errors are R(phi)(R(alpha)(p_k + d_k) - p_k)
    - e up to a translation), the same window, Lipschitz bisection and resolution,
    vectorized over the samples (_FitsAtSomeTurn)."""
    d = np.asarray(pin_offsets_m, float)
    out = InsertableMask(d, delta_m)
    rest = (~out).nonzero()[0]
    if len(rest) == 0 or d.shape[1] < 2:
        return out
    p = np.asarray(nominal_pin_xy_m, float)[: d.shape[1]]
    uniform = UniformTolerance(delta_m)
    if uniform is None:  # per-pin tolerances (parts of a few pins): the reference test per sample
        zero = np.zeros(2)
        out[rest] = [is_insertable_with_yaw(p, d[i], zero, 0.0, delta_m, resolution_m) for i in rest]
        return out
    out[rest] = _FitsAtSomeTurn(d[rest], float(uniform), p, resolution_m)
    return out


def _FitsAtSomeTurn(d: np.ndarray, delta_m: float, p: np.ndarray, resolution_m: float) -> np.ndarray:
    """(n,) for samples (n, K, 2) and one delta: some alpha within the yaw window
    (components.yaw_window_rad) at which the points q_k = R(alpha)(p_k + d_k) - p_k fit in
    a circle of radius delta. f(alpha), the radius of their smallest enclosing circle,
    is r_s-Lipschitz (r_s = max |p_k + d_k|): intervals of half-width h about alpha with
    f - r_s h > delta are excluded, the others halved (all samples' intervals at once)
    until one fits or each is excluded or narrower than resolution_m of pin motion. Only
    the bent pins and the straight pins on the hull of the straight ones matter (the
    straight q_k are a linear image of their p_k, and the farthest point of a convex hull
    from any centre is a vertex)."""
    n = len(d)
    out = np.zeros(n, dtype=bool)
    # The distance between two tips does not turn: when it differs from their holes' by
    # more than 2 delta no pose fits (most non-insertable bends), so only the rest is searched.
    gaps_p = np.linalg.norm(p[:, None] - p[None], axis=-1)
    possible = np.ones(n, dtype=bool)
    step = max(1, 1_000_000 // (len(p) ** 2))
    for start in range(0, n, step):
        s_k = p[None] + d[start : start + step]
        gaps_s = np.linalg.norm(s_k[:, :, None] - s_k[:, None], axis=-1)
        possible[start : start + step] = ~np.any(np.abs(gaps_s - gaps_p) > 2.0 * delta_m, axis=(1, 2))
    search = possible.nonzero()[0]
    if len(search) == 0:
        return out
    d = d[search]
    bent = np.any(d != 0.0, axis=-1)
    # Each sample's relevant pins; the samples with as many of them together.
    hulls: dict[bytes, np.ndarray] = {}  # per set of straight pins (few distinct ones)
    rows = []
    for b in bent:
        key = np.packbits(b).tobytes()
        if key not in hulls:
            hulls[key] = _HullPins(p, (~b).nonzero()[0])
        rows.append(np.concatenate([b.nonzero()[0], hulls[key]]))
    sizes = np.array([len(r) for r in rows])
    if len(rows) < 1000:  # few samples: one batch, padded with each sample's first pin (a repeated point changes no circle)
        rows = [np.concatenate([r, np.full(sizes.max() - len(r), r[0])]) for r in rows]
        sizes = np.full(len(rows), sizes.max())
    r_s_all = np.max(np.linalg.norm(p[None] + d, axis=-1), axis=1)
    # components.yaw_window_rad per sample: the two pins farthest apart (L) must both fit.
    gaps = np.linalg.norm(p[:, None] - p[None], axis=-1)
    j, k = np.unravel_index(int(np.argmax(gaps)), gaps.shape)
    slack_jk = 2.0 * delta_m + np.linalg.norm(d[:, j] - d[:, k], axis=-1)
    windows = 2.0 * np.arcsin(np.minimum(1.0, slack_jk / (2.0 * float(gaps[j, k]))))
    fitted = np.zeros(len(d), dtype=bool)
    for m in np.unique(sizes):
        group = (sizes == m).nonzero()[0]
        pins = np.array([rows[i] for i in group])
        s = np.take_along_axis(p[None] + d[group], pins[..., None], axis=1)  # (g, m, 2) p_k + d_k
        base = p[pins]  # (g, m, 2) p_k
        r_s = r_s_all[group]
        sample, alpha, half = np.arange(len(group)), np.zeros(len(group)), windows[group]
        while len(sample):
            q = rotate_xy(s[sample], alpha[:, None]) - base[sample]
            slack = delta_m + r_s[sample] * half
            # Half the diameter bounds the enclosing radius from below: most intervals are
            # excluded by it, and the exact radius is computed for the rest.
            lower = 0.5 * np.max(np.linalg.norm(q[:, :, None] - q[:, None], axis=-1), axis=(1, 2))
            f = np.full(len(sample), np.inf)
            near = (lower <= slack).nonzero()[0]
            f[near] = _EnclosingRadii(q[near])
            fits = f <= delta_m + 1e-15
            found = group[sample[fits]]
            fitted[found] = True
            keep = ~fitted[group[sample]] & (f <= slack) & (r_s[sample] * half >= resolution_m)
            sample, alpha, half = sample[keep], alpha[keep], half[keep]
            sample = np.concatenate([sample, sample])
            alpha = np.concatenate([alpha - 0.5 * half, alpha + 0.5 * half])
            half = np.concatenate([half, half]) * 0.5
    out[search] = fitted
    return out


def _HullPins(p: np.ndarray, pins: np.ndarray) -> np.ndarray:
    """The pins among `pins` at the vertices of their positions' convex hull (all of them
    when fewer than four or collinear: then the two extremes of the line suffice, but
    all are kept)."""
    if len(pins) <= 3:
        return pins
    from scipy.spatial import ConvexHull, QhullError

    try:
        vertices: np.ndarray = pins[ConvexHull(p[pins]).vertices]
        return vertices
    except QhullError:  # collinear: the two pins farthest apart span the segment
        gap = np.linalg.norm(p[pins][:, None] - p[pins][None], axis=-1)
        i, j = np.unravel_index(int(np.argmax(gap)), gap.shape)
        return pins[[i, j]]


def _EnclosingRadii(points: np.ndarray, chunk_elements: int = 2_000_000) -> np.ndarray:
    """(n,) the radius of the smallest circle enclosing each set of points (n, m, 2): the
    smallest of the circles on each pair (diameter) and triple (circumcircle) of its points
    that covers them all (components.smallest_enclosing_radius_hull, vectorized)."""
    n, m = points.shape[:2]
    if m == 1:
        return np.zeros(n)
    i, j = np.triu_indices(m, 1)
    triples = np.array([(a, b, c) for a in range(m) for b in range(a + 1, m) for c in range(b + 1, m)], dtype=int)
    out = np.empty(n)
    candidates = len(i) + len(triples)
    step = max(1, chunk_elements // (candidates * m))
    for start in range(0, n, step):
        q = points[start : start + step]
        centres = [0.5 * (q[:, i] + q[:, j])]
        radii = [0.5 * np.linalg.norm(q[:, i] - q[:, j], axis=-1)]
        if len(triples):
            a, b, c = q[:, triples[:, 0]], q[:, triples[:, 1]], q[:, triples[:, 2]]
            det = 2.0 * (
                a[..., 0] * (b[..., 1] - c[..., 1]) + b[..., 0] * (c[..., 1] - a[..., 1]) + c[..., 0] * (a[..., 1] - b[..., 1])
            )
            a2, b2, c2 = (np.sum(v * v, axis=-1) for v in (a, b, c))
            with np.errstate(divide="ignore", invalid="ignore"):
                ux = (a2 * (b[..., 1] - c[..., 1]) + b2 * (c[..., 1] - a[..., 1]) + c2 * (a[..., 1] - b[..., 1])) / det
                uy = (a2 * (c[..., 0] - b[..., 0]) + b2 * (a[..., 0] - c[..., 0]) + c2 * (b[..., 0] - a[..., 0])) / det
            centre = np.stack([ux, uy], axis=-1)
            radius = np.where(np.abs(det) > 1e-30, np.linalg.norm(a - centre, axis=-1), np.inf)
            centres.append(np.where(np.isfinite(radius)[..., None], centre, 0.0))
            radii.append(radius)
        centre_all, radius_all = np.concatenate(centres, axis=1), np.concatenate(radii, axis=1)  # (c, C, 2), (c, C)
        dist = np.linalg.norm(q[:, None, :, :] - centre_all[:, :, None, :], axis=-1)  # (c, C, m)
        covers = np.all(dist <= radius_all[..., None] * (1 + 1e-9) + 1e-15, axis=-1)
        out[start : start + step] = np.min(np.where(covers, radius_all, np.inf), axis=1)
    return out


def _DiscsShareAPoint(d: np.ndarray, bent: np.ndarray, m: int, delta_m: float) -> np.ndarray:
    """(n,) InsertableMask's general case for samples (n, K, 2) with at most m - 1 bent pins
    each: the bent pins, then straight ones (0), m points in all. Cheap tests first: the
    bounding box's centre within delta of every point (yes), two points more than 2 delta
    apart (no); the rest by the candidates (disc centres, pairwise circle crossings). On
    per-axis (n, m) arrays: the sums of squares over the 2 axes written out."""
    order = (~bent).argsort(axis=1, kind="stable")[:, :m]
    pts = d[np.arange(len(d))[:, None], order]  # (n, m, 2)
    px, py = pts[..., 0], pts[..., 1]
    tol = delta_m * delta_m * (1.0 + 1e-9) + 1e-24
    gx = px - (0.5 * (px.min(axis=1) + px.max(axis=1)))[:, None]
    gy = py - (0.5 * (py.min(axis=1) + py.max(axis=1)))[:, None]
    yes = (gx * gx + gy * gy <= tol).all(axis=1)
    dx, dy = px[:, :, None] - px[:, None, :], py[:, :, None] - py[:, None, :]
    pair2 = dx * dx + dy * dy  # (n, m, m)
    no = (pair2.reshape(len(pts), -1) > 4.0 * tol).any(axis=1)
    out: np.ndarray = yes.copy()
    hard = (~yes & ~no).nonzero()[0]
    if len(hard) == 0:
        return out
    px, py = px[hard], py[hard]
    centre_ok = (pair2[hard] <= tol).all(axis=2).any(axis=1)
    i, j = _PairIndices(m)
    ax, ay, bx, by = px[:, i], py[:, i], px[:, j], py[:, j]  # (n, P)
    mx, my = 0.5 * (ax + bx), 0.5 * (ay + by)
    abx, aby = bx - ax, by - ay
    dist2 = abx * abx + aby * aby
    h2 = delta_m * delta_m - 0.25 * dist2
    valid = (h2 >= 0) & (dist2 > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.sqrt(np.maximum(h2, 0.0)) / np.sqrt(dist2)
        ux, uy = -aby * f, abx * f  # the half-chord perpendicular to ab
    cx = np.concatenate([mx + ux, mx - ux], axis=1)[:, :, None] - px[:, None, :]  # (n, 2P, m)
    cy = np.concatenate([my + uy, my - uy], axis=1)[:, :, None] - py[:, None, :]
    inside = (cx * cx + cy * cy <= tol).all(axis=2) & np.concatenate([valid, valid], axis=1)
    out[hard] = centre_ok | inside.any(axis=1)
    return out


@functools.lru_cache(maxsize=64)
def _PairIndices(m: int) -> tuple[np.ndarray, np.ndarray]:
    """np.triu_indices(m, 1), memoized (it costs more than the rest of a small mask)."""
    i, j = np.triu_indices(m, 1)
    i.flags.writeable = j.flags.writeable = False
    return i, j


def _InsertableMaskPerPin(d: np.ndarray, delta_m: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """InsertableMask with per-pin tolerances delta_k (K,) (components.discs_intersect,
    vectorized): the discs are the bent pins' with their own delta_k and one at 0 with the
    smallest delta_k of the straight pins (the others contain it); candidates are their
    centres and the pairwise crossings of their circles. Samples are taken in groups of
    the same number of bent pins, so the arrays are as small as each group allows."""
    n = len(d)
    out = np.ones(n, dtype=bool)
    bent = np.any(d != 0.0, axis=-1)
    num_bent = bent.sum(axis=1)
    for nb in np.unique(num_bent):
        index = np.flatnonzero(num_bent == nb)
        if nb == 0:
            continue  # every pin straight: x = 0 fits
        for start in range(0, len(index), chunk):
            rows = index[start : start + chunk]
            out[rows] = _PerPinDiscsShareAPoint(d[rows], bent[rows], delta_m, int(nb))
    return out


def _PerPinDiscsShareAPoint(d: np.ndarray, bent: np.ndarray, delta_m: np.ndarray, nb: int) -> np.ndarray:
    """(n,) for samples with nb bent pins each: whether the bent pins' discs and the disc at
    0 of the tightest straight pin have a common point."""
    n = len(d)
    order = np.argsort(~bent, axis=1, kind="stable")[:, :nb]  # the bent pins
    rows = np.arange(n)[:, None]
    straight_min = np.min(np.where(bent, np.inf, delta_m), axis=1)  # inf: no straight pin
    pts = np.concatenate([d[rows, order], np.zeros((n, 1, 2))], axis=1)  # (n, nb + 1, 2)
    r = np.concatenate([np.broadcast_to(delta_m, bent.shape)[rows, order], straight_min[:, None]], axis=1)
    i, j = np.triu_indices(nb + 1, 1)
    a, b, ra, rb = pts[:, i], pts[:, j], r[:, i], r[:, j]
    ab = b - a
    dist2 = np.sum(ab * ab, axis=-1)
    dist = np.sqrt(dist2)
    with np.errstate(invalid="ignore", divide="ignore"):
        along = (ra * ra - rb * rb + dist2) / (2.0 * dist)
        h2 = ra * ra - along * along
        valid = np.isfinite(ra) & np.isfinite(rb) & (dist > 0) & (h2 >= 0)
        unit = ab / np.where(dist > 0, dist, 1.0)[..., None]
        h = np.sqrt(np.where(valid, h2, 0.0))
        base = a + unit * np.where(valid, along, 0.0)[..., None]
    normal = np.stack([-unit[..., 1], unit[..., 0]], axis=-1) * h[..., None]
    cands = np.concatenate([pts, base + normal, base - normal], axis=1)  # (n, nb + 1 + 2P, 2)
    cvalid = np.concatenate([np.isfinite(r), valid, valid], axis=1)
    tol = r * r * (1.0 + 1e-9) + 1e-24  # inf for a missing straight disc: always inside
    gap2 = np.sum((cands[:, :, None, :] - pts[:, None, :, :]) ** 2, axis=-1)
    inside = np.all(gap2 <= tol[:, None, :], axis=2) & cvalid
    shared: np.ndarray = inside.any(axis=1)
    return shared


def _TriangleEnclosingRadiusAt0(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """_TriangleEnclosingRadius(0, a, b) to the last bit, on per-axis arrays (fewer calls)."""
    ax, ay, bx, by = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
    ux, uy = ax - bx, ay - by
    a2, b2, c2 = ux * ux + uy * uy, bx * bx + by * by, ax * ax + ay * ay
    longest2 = np.maximum(np.maximum(a2, b2), c2)
    not_acute = 2.0 * longest2 >= a2 + b2 + c2
    cross = ax * by - ay * bx
    with np.errstate(divide="ignore", invalid="ignore"):
        circum = np.sqrt(a2 * b2 * c2) / (2.0 * np.abs(cross))
    radius: np.ndarray = np.where(not_acute | (cross == 0), 0.5 * np.sqrt(longest2), circum)
    return radius


@functools.lru_cache(maxsize=8)
def ClassPrior(
    num_pins: int,
    p_bend: float,
    rho_max_m: float,
    delta_m: float | tuple[float, ...],
    bendable: tuple[bool, ...] | None,
    prior_draws: int,
    nominal_pin_xy_m: tuple[tuple[float, float], ...] | None = None,
) -> tuple[float, np.ndarray]:
    """(pi_N, the non-insertable draws (M, K, 2), read-only) from prior_draws defect draws of
    a fixed stream, with delta or per-pin delta_k and pegs (bendable False) never bent:
    deterministic, so it is memoized (the same part in a learning loop or an episode series
    costs it once per process; a 40-pin part takes seconds). nominal_pin_xy_m (a model with
    yaw): insertable when some turn fits too (InsertableMaskWithYaw)."""
    d = DefectModel(p_bend, rho_max_m).sample_pin_offsets_m(num_pins, np.random.default_rng(12345), size=prior_draws)
    if bendable is not None:
        d = d * np.asarray(bendable, float)[:, None]
    delta = np.asarray(delta_m, float) if isinstance(delta_m, tuple) else delta_m
    if nominal_pin_xy_m is None:
        ins = InsertableMask(d, delta)
    else:
        ins = InsertableMaskWithYaw(d, delta, np.asarray(nominal_pin_xy_m, float))
    bank = d[~ins]
    bank.flags.writeable = False
    return 1.0 - float(np.mean(ins)), bank


@dataclass(frozen=True)
class _CopTerms:
    """A history's CoP observations as its likelihood needs them: the failures with one
    (None: none), whether every failure has one, the CoPs (F', 1, 2), their noise² + model
    error² (F', 1) and the footprint of the outlier density."""

    seen: list[int] | None
    all_seen: bool
    cop: np.ndarray
    base_var: np.ndarray
    footprint_area_m2: float
    tip_heights: bool = True  # whether FirstContacts can differ from the touching tips


@dataclass
class ContactPosterior(TolerancePosterior):
    """TolerancePosterior whose samples are conditioned on contact observations too, and
    drawn from a prior tilted towards non-insertable hypotheses for P(insertable).

    One population of num_samples / (1 - f) samples (f = uninsertable_fraction) targets
    the tilted prior q x likelihood, where q gives the non-insertable class the mass f
    instead of its prior mass pi_N (2-3 % in the paper regime) and the insertable class
    1 - f instead of pi_I; within a class q is the prior. A sample of class c then carries
    the importance weight pi_c / q_c, so with n_I and n_N samples of each class

        P(insertable | history) = n_I pi_I / (1 - f) / (n_I pi_I / (1 - f) + n_N pi_N / f).

    The moves may change a sample's class (the tilt enters their Metropolis-Hastings
    ratio), so hypotheses near the boundary mix between the two. The arrays the search
    reads (board_error_m, tip_offsets_m, ...) are the insertable samples, which all have
    the same weight after each resampling."""

    contact: ContactModelConfig = field(default_factory=ContactModelConfig)
    nominal_pin_xy_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    lever_arm: float = 0.107
    tip_height_m: np.ndarray | None = None  # (K,) L_max - L_k: which touching tips bear the load
    uninsertable_fraction: float = 0.2  # f: the tilted prior's non-insertable mass (now)
    # f at reset; with balance_classes, each failure lowers f towards B / (1 + B) (never
    # above this, never below min_uninsertable_fraction), so that once the history speaks
    # against insertability both classes keep about half the samples and B is estimated
    # from hundreds of insertable samples, not the few a fixed f leaves.
    base_uninsertable_fraction: float = 0.2
    balance_classes: bool = False
    min_uninsertable_fraction: float = 1e-4
    min_move_sweeps: int = 4  # sweeps after each failure before the kernel may stop early
    # Non-insertable pin offsets (M, K, 2) from the prior draws that estimated pi_N; each
    # reset draws its non-insertable samples from them, every one with its pins permuted
    # and its bends turned by one random angle (the prior is invariant under both, and so
    # is insertability), with fresh board errors.
    uninsertable_bank_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    log_prior_insertable: float = 0.0  # log pi_I
    log_prior_uninsertable: float = -math.inf  # log pi_N
    observations: list[ContactObservation | None] = field(default_factory=list)  # per failure
    rejected: list[str] = field(default_factory=list)  # why each rejected wrench was rejected
    # The whole population: e (N, 2), d (N, K, 2) in pin order, history log-likelihood
    # (N,) and class (N,) (True: insertable).
    all_e: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    all_d: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    all_log_lik: np.ndarray = field(default_factory=lambda: np.zeros(0))
    all_insertable: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    @classmethod
    def FromContactConfig(
        cls,
        config: PimConfig,
        contact: ContactModelConfig,
        component: ComponentSpec,
        board: BoardSpec,
        defects: DefectModel,
        uninsertable_fraction: float,
        prior_draws: int = 100_000,
    ) -> "ContactPosterior":
        base = TolerancePosterior.FromConfig(config, component, board, defects)
        post = cls(
            model=base.model,
            num_samples=base.num_samples,
            rejection_budget_per_sample=base.rejection_budget_per_sample,
            num_move_sweeps=base.num_move_sweeps,
            move_step_m=base.move_step_m,
            contact=contact,
            nominal_pin_xy_m=component.nominal_pin_xy_m(),
            lever_arm=ComponentLeverArm_m(component),
            tip_height_m=TipHeights_m(component),
        )
        # The class prior, once per part from a fixed stream (deterministic, memoized).
        delta = np.atleast_1d(np.asarray(base.model.delta_m, float))
        bendable = None if base.model.bendable is None else tuple(bool(b) for b in base.model.bendable)
        p_un, post.uninsertable_bank_m = ClassPrior(
            component.num_pins,
            defects.p_bend,
            defects.rho_max_m,
            float(delta[0]) if len(delta) == 1 or np.all(delta == delta[0]) else tuple(float(x) for x in delta),
            bendable,
            prior_draws,
            tuple(map(tuple, component.nominal_pin_xy_m().tolist())) if base.model.yaw else None,
        )
        post.min_move_sweeps = int(config.contact_min_move_sweeps)
        post.log_prior_uninsertable = math.log(p_un) if p_un > 0 else -math.inf
        post.log_prior_insertable = math.log1p(-p_un) if p_un < 1 else -math.inf
        post.uninsertable_fraction = float(uninsertable_fraction) if 0.0 < p_un < 1.0 else float(p_un >= 1.0)
        post.base_uninsertable_fraction = post.uninsertable_fraction
        post.balance_classes = bool(config.balance_classes)
        return post

    @property
    def footprint_area_m2(self) -> float:
        """The area over which an outlier CoP is uniform: the pins' reach plus 1 mm around."""
        span = np.ptp(self.nominal_pin_xy_m, axis=0) + 2.0 * self.model.defects.rho_max_m + 2e-3
        return float(np.prod(span))

    @property
    def _delta_m(self) -> float | np.ndarray:
        """The tolerance of the insertability test: one, or (K,) per pin."""
        return self.model.delta_m

    def _insertable_mask(self, d: np.ndarray, bent: np.ndarray | None = None) -> np.ndarray:
        """The class of samples (N, K, 2): InsertableMask, or with yaw InsertableMaskWithYaw
        (the socket may turn: a sample that fits only at another turn is insertable).
        `bent` (N, K): which pins are bent, when the caller has it."""
        if self.model.yaw:
            return InsertableMaskWithYaw(d, self._delta_m, self.nominal_pin_xy_m)
        return InsertableMask(d, self._delta_m, bent)

    def _exchange_groups(self) -> list[np.ndarray]:
        """The pins that the prior and insertability treat alike (bendable, one delta_k):
        a sample's pins may be permuted within each group."""
        k = self.model.num_pins
        delta = np.broadcast_to(np.asarray(self.model.delta_m, float), (k,))
        bendable = np.ones(k, bool) if self.model.bendable is None else np.asarray(self.model.bendable, bool)
        keys = sorted({(bool(b), float(x)) for b, x in zip(bendable, delta)})
        return [np.flatnonzero((bendable == b) & (delta == x)) for b, x in keys]

    def _log_tilt(self, insertable: np.ndarray) -> np.ndarray:
        """log q_c / pi_c per sample: the tilted prior's density over the prior's."""
        f = self.uninsertable_fraction
        with np.errstate(divide="ignore"):
            t_ins = math.log1p(-f) - self.log_prior_insertable if f < 1 else -math.inf
            t_non = math.log(f) - self.log_prior_uninsertable if f > 0 else -math.inf
        return np.where(insertable, t_ins, t_non)

    # --- reset and conditioning -----------------------------------------------------------

    def reset(self, rng: np.random.Generator) -> None:
        self.failed_xy_m = np.zeros((0, self.model.pose_dim))
        self.observations, self.rejected = [], []
        self.uninsertable_fraction = self.base_uninsertable_fraction
        total = round(self.num_samples / max(1e-9, 1.0 - self.uninsertable_fraction))
        n_non = total - self.num_samples if self.uninsertable_fraction < 1 else total
        e_i, d_i = self._draw_insertable(total - n_non, rng)
        e_n, d_n = self._draw_uninsertable(n_non, rng)
        self.all_e, self.all_d = np.concatenate([e_i, e_n]), np.concatenate([d_i, d_n])
        self.all_log_lik = np.zeros(len(self.all_e))
        self.all_insertable = np.concatenate([np.ones(len(e_i), bool), np.zeros(len(e_n), bool)])
        self._publish()

    def _draw_insertable(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """n prior draws of insertable hypotheses (by rejection, within 20 n draws)."""
        es, ds, have, budget = [], [], 0, 20 * n
        while have < n and budget > 0:
            batch = min(budget, max(256, 2 * (n - have)))
            budget -= batch
            e, d = self.model.sample(batch, rng)
            ok = np.flatnonzero(self._insertable_mask(d))[: n - have]
            es.append(e[ok])
            ds.append(d[ok])
            have += len(ok)
        if not es:
            return np.zeros((0, self.model.pose_dim)), np.zeros((0, self.model.num_pins, 2))
        return np.concatenate(es), np.concatenate(ds)

    def _draw_uninsertable(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        bank = self.uninsertable_bank_m
        if len(bank) == 0 or n <= 0:
            return np.zeros((0, self.model.pose_dim)), np.zeros((0, self.model.num_pins, 2))
        d = bank[rng.integers(len(bank), size=n)].copy()
        if self.model.yaw:  # a turn fits a pattern of bends: permuted or turned bends may fit
            e = self.model.sample_board_error(n, rng)
            return np.column_stack([e, rng.standard_normal(n) * self.model.sigma_yaw_rad]), d
        for group in self._exchange_groups():
            shuffled = group[np.argsort(rng.random((n, len(group))), axis=1)]
            d[:, group] = d[np.arange(n)[:, None], shuffled]
        angle = rng.uniform(0.0, 2.0 * np.pi, n)
        c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
        d = np.stack([c * d[..., 0] - s * d[..., 1], s * d[..., 0] + c * d[..., 1]], axis=-1)
        e = self.model.sample_board_error(n, rng)
        if self.model.yaw:  # the board's yaw, drawn last
            e = np.column_stack([e, rng.standard_normal(n) * self.model.sigma_yaw_rad])
        return e, d

    def condition_contact(
        self, failed_xy_m: np.ndarray, observations: list[ContactObservation | None], rng: np.random.Generator
    ) -> None:
        """Adds failures (F, 2) (or poses (F, 3) with yaw) with their observations
        (ContactObservation or None each): per failure, reweights by its likelihood,
        resamples and moves."""
        failed_xy_m = self.poses(failed_xy_m)
        for xy, obs in zip(failed_xy_m, observations):
            self.failed_xy_m = np.vstack([self.failed_xy_m, xy[None]])
            self.observations.append(obs)
            if len(self.all_e) == 0:
                continue
            inc = self._log_lik(self.all_e, self.all_d, xy[None], [obs])
            top = float(np.max(inc))
            if not math.isfinite(top):  # nothing explains the history
                keep = np.zeros(len(self.all_e), bool)
                self.all_e, self.all_d, self.all_log_lik = self.all_e[keep], self.all_d[keep], self.all_log_lik[keep]
                self.all_insertable = self.all_insertable[keep]
                continue
            w = np.exp(inc - top)
            n = len(w)
            w = w * self._rebalance(w)
            cum = np.cumsum(w / w.sum())
            pick = np.minimum(np.searchsorted(cum, (rng.random() + np.arange(n)) / n), n - 1)
            self.all_e, self.all_d = self.all_e[pick], self.all_d[pick]
            self.all_log_lik, self.all_insertable = (self.all_log_lik + inc)[pick], self.all_insertable[pick]
            first = np.ones(n, bool)
            first[1:] = pick[1:] != pick[:-1]  # systematic resampling: duplicates are adjacent
            self._move(rng, distinct=first)
        self._publish()

    def _rebalance(self, w: np.ndarray) -> np.ndarray | float:
        """With balance_classes: sets f for the next target from the Bayes factor that the
        reweighted population w (N,) estimates, f = B / (1 + B) within
        [min_uninsertable_fraction, base_uninsertable_fraction] (the tilted odds I : N
        are B (1 - f) / f, so about 1 : 1), and returns each sample's factor q'_c / q_c
        that moves the weights to the new tilt (1 if f is unchanged)."""
        if not self.balance_classes or not 0.0 < self.uninsertable_fraction < 1.0:
            return 1.0
        w_ins = float(np.sum(w[self.all_insertable]))
        w_non = float(np.sum(w)) - w_ins
        if w_ins <= 0.0 or w_non <= 0.0:
            return 1.0
        f = self.uninsertable_fraction
        bf = w_ins / w_non * f / (1.0 - f)
        f_new = min(self.base_uninsertable_fraction, max(self.min_uninsertable_fraction, bf / (1.0 + bf)))
        self.uninsertable_fraction = f_new
        factor: np.ndarray = np.where(self.all_insertable, (1.0 - f_new) / (1.0 - f), f_new / f)
        return factor

    def condition(self, failed_xy_m: np.ndarray, rng: np.random.Generator) -> None:
        """Pass/fail failures only (no wrench)."""
        failed_xy_m = self.poses(failed_xy_m)
        self.condition_contact(failed_xy_m, [None] * len(failed_xy_m), rng)

    def _move(self, rng: np.random.Generator, sweeps: int | None = None, distinct: np.ndarray | None = None) -> None:
        """`sweeps` (default num_move_sweeps) sweeps of a random-scan Metropolis-Hastings
        kernel (one likelihood evaluation per sweep). With `distinct` ((N,) the samples
        that are not a resampled duplicate), the sweeps stop early, after min_move_sweeps,
        once all but a tenth of the samples are distinct (moved at least once, or never
        duplicated): after the first failures most proposals are accepted and a few sweeps
        rejuvenate the whole population, after many the kernel runs all its sweeps. Each
        sample draws one proposal:

        - a random walk on e, its step drawn from a scale mixture (move_step_m and 1/4
          and 1/16 of δ): after a few failures the posterior of e is δ-narrow, where Σ-sized
          steps are all rejected;
        - a random walk on one bent pin's offset (same δ scales; the bent prior's density
          ∝ 1/ρ within ρmax enters the ratio): the bend that explains the failures is
          pinned to a small region the prior redraws below rarely hit;
        - e and every bent pin shifted together (the bent tips keep their place relative
          to their holes, the straight ones move);
        - one pin redrawn from its prior; one pin's bend redrawn (a straight pin stays);
        - once there is a CoP, a whole new sample from a guided prior (`_guided`).

        The target is the tilted prior times the history's likelihood, so a proposal that
        changes the class adds the tilt's ratio."""
        e, d, lik, cls = self.all_e, self.all_d, self.all_log_lik, self.all_insertable
        n, k = d.shape[:2]
        if n == 0:
            return
        guide = self._guide_pins()
        terms = self._cop_terms(self.observations)  # the history's constants, once for all sweeps
        rows = np.arange(n)
        defects = self.model.defects
        rho_max = defects.rho_max_m
        bendable_pins = np.arange(k) if self.model.bendable is None else np.flatnonzero(self.model.bendable)
        if len(bendable_pins) == 0:
            bendable_pins = np.arange(k)  # nothing bends: the pin moves redraw zeros
        can_guide = guide is not None and 0.0 < defects.p_bend < 1.0
        guide_cdf = None if guide is None else _GuideCdf(guide)
        delta = self._delta_m
        delta_s = float(np.min(np.atleast_1d(delta)))  # the step scale: the tightest tolerance
        exchangeable = self.model.exchangeable
        log_density = self.model.board_error_log_density
        gaussian_xy = self.model.dof == 0 and not self.model.yaw  # its density written out below
        e_sigma = np.where(self.model.sigma_pose > 0, self.model.sigma_pose, 1.0)
        dims = e.shape[1]
        e_step = np.broadcast_to(np.asarray(self.move_step_m, float), (e.shape[1],))
        fine = [np.concatenate([f * delta_s * self._e_axes, f * e_step[2:]]) for f in (0.25, 0.0625)]
        e_scales = np.array([e_step, *fine])  # (3, dims of e)
        d_scales = np.array([0.25 * delta_s, 0.0625 * delta_s])
        num_kinds = 6 if can_guide else 5
        tilt_ins, tilt_non = (float(t) for t in self._log_tilt(np.array([True, False])))
        tilt_best = max(tilt_ins, tilt_non)
        # Which pins of each sample are bent, carried from sweep to sweep (updated where a
        # move is accepted) instead of recomputed from d.
        bent_old = (d[..., 0] != 0.0) | (d[..., 1] != 0.0)  # (n, k)
        nb = bent_old.sum(axis=1)  # (n,) how many, carried the same way
        e, d, lik, cls = e.copy(), d.copy(), lik.copy(), cls.copy()  # updated in place where accepted
        with np.errstate(divide="ignore", invalid="ignore"):  # ratios of proposals outside the prior: -inf
            for sweep in range(self.num_move_sweeps if sweeps is None else sweeps):
                if distinct is not None and sweep >= self.min_move_sweeps and distinct.mean() >= 0.9:
                    break
                kind = rng.integers(num_kinds, size=n)
                is_walk, is_redraw = kind == 0, kind == 1
                e_new, d_new = e.copy(), d.copy()
                log_q = np.zeros(n)
                # 0: walk on e (with yaw, e is (n, 3): the turn walks at its own scales).
                walk = is_walk.nonzero()[0]
                e_new[walk] += rng.standard_normal((len(walk), dims)) * e_scales[rng.integers(3, size=len(walk))]
                # 1, 2: redraws from the prior.
                which = bendable_pins[rng.integers(len(bendable_pins), size=n)]
                redraw = is_redraw.nonzero()[0]
                d_new[redraw, which[redraw]] = defects.sample_pin_offsets_m(1, rng, size=len(redraw))[:, 0]
                bent_which = bent_old[rows, which]
                is_rebend = kind == 2
                rebend = (is_rebend & bent_which).nonzero()[0]
                rho = rng.uniform(0.0, rho_max, len(rebend))
                angle = rng.uniform(0.0, 2.0 * np.pi, len(rebend))
                if len(rebend):
                    d_new[rebend, which[rebend], 0] = rho * np.cos(angle)
                    d_new[rebend, which[rebend], 1] = rho * np.sin(angle)
                # 3: walk on one bent pin, chosen uniformly among the sample's bent pins (their
                # number does not change, so the choice is symmetric).
                local = ((kind == 3) & (nb > 0)).nonzero()[0]
                if len(local):
                    rank = (rng.random(len(local)) * nb[local]).astype(int)
                    pin = (bent_old[local].cumsum(axis=1) > rank[:, None]).argmax(axis=1)
                    step = d_scales[rng.integers(2, size=len(local))][:, None]
                    pin_old = d[local, pin]
                    pin_new = pin_old + rng.standard_normal((len(local), 2)) * step
                    d_new[local, pin] = pin_new
                    rho_old, rho_new = _Norm2(pin_old), _Norm2(pin_new)
                    log_q[local] = np.where(rho_new <= rho_max, np.log(rho_old) - np.log(rho_new), -np.inf)
                # 4: e and the bent pins shifted by one step.
                is_shift = kind == 4
                shift = is_shift.nonzero()[0]
                if len(shift):
                    step_xy = rng.standard_normal((len(shift), 2)) * e_scales[1 + rng.integers(2, size=len(shift)), :2]
                    e_new[shift, :2] += step_xy
                    bent_shift = bent_old[shift]
                    d_old_shift = d[shift]
                    d_new_shift = d_old_shift + step_xy[:, None, :] * bent_shift[..., None]
                    d_new[shift] = d_new_shift
                    rho_old = np.where(bent_shift, _Norm2(d_old_shift), 1.0)
                    rho_new = np.where(bent_shift, _Norm2(d_new_shift), 1.0)
                    log_q[shift] = np.where(
                        (rho_new <= rho_max).all(axis=1), (np.log(rho_old) - np.log(rho_new)).sum(axis=1), -np.inf
                    )
                moved_e = (is_walk | is_shift).nonzero()[0]
                if len(moved_e):  # the prior's ratio, new and old rows in one call (each row its own)
                    both = np.concatenate([e_new[moved_e], e[moved_e]])
                    if gaussian_xy:  # board_error_log_density's arithmetic, written out
                        both /= e_sigma
                        both *= both
                        log_prior = -0.5 * (both[:, 0] + both[:, 1])
                    else:
                        log_prior = log_density(both)
                    log_q[moved_e] += log_prior[: len(moved_e)] - log_prior[len(moved_e) :]
                # 5: guided independence proposal.
                if guide is not None:
                    guided = (kind == 5).nonzero()[0]
                    if len(guided):
                        e_guided, d_guided = self._guided(len(guided), guide, rng, guide_cdf)
                        e_new[guided], d_new[guided] = e_guided, d_guided
                        log_q[guided] = self._log_guide_ratio(d, guide, bent_old[guided]) - self._log_guide_ratio(d_guided, guide)
                # The new class. Straightening a pin while another stays straight only removes a
                # point from the set {0} + {d_k} (an insertable sample stays so); bending a
                # straight pin while another stays straight only adds one (a non-insertable
                # sample stays so); the walk on e leaves d as it is.
                bent_new = (d_new[..., 0] != 0.0) | (d_new[..., 1] != 0.0)
                nb_new = bent_new.sum(axis=1)
                finite_q = np.isfinite(log_q)
                if exchangeable:
                    safe = np.where(cls, ~bent_new[rows, which] & (nb_new <= k - 2), ~bent_which & (nb <= k - 2))
                    safe = ((safe & (is_redraw | is_rebend)) | is_walk) & finite_q
                else:
                    # (Per-pin tolerances or pegs: a straight pin is not like every other; only
                    # the walk on e is known to keep the class.)
                    safe = is_walk & finite_q
                # The history's likelihood only where the proposal moved the sample and its
                # ratio is finite: an unmoved sample keeps its log-likelihood, which is bit for bit
                # what the history's would give (a failure's terms add in order either way), and a
                # proposal outside the prior is rejected whatever its likelihood.
                moved = (finite_q & (_AnyAlongLast(e_new != e) | _AnyAlongLast((d_new != d).reshape(n, -1)))).nonzero()[0]
                lik_new = np.where(finite_q, lik, -np.inf)
                if len(moved):
                    rows_eval = _AtLeastTwo(moved)
                    lik_new[rows_eval] = self._history_log_lik(e_new[rows_eval], d_new[rows_eval], terms)
                log_u = np.log(rng.random(n))
                log_ratio = lik_new - lik + log_q
                tilt_old = np.where(cls, tilt_ins, tilt_non)  # self._log_tilt(cls)
                # The class (an enclosing-circle test) only where the move could be accepted
                # with the more favourable of the two classes.
                idx = (~safe & np.isfinite(lik_new) & (log_u < log_ratio + (tilt_best - tilt_old))).nonzero()[0]
                cls_new = cls.copy()
                if len(idx):
                    cls_new[idx] = self._insertable_mask(d_new[idx], bent_new[idx])
                log_ratio = log_ratio + np.where(cls_new, tilt_ins, tilt_non) - tilt_old
                accept = (log_u < log_ratio) & np.isfinite(lik_new) & np.isfinite(log_ratio)
                tested = safe.copy()
                tested[idx] = True
                accept &= tested
                np.copyto(e, e_new, where=accept[:, None])
                np.copyto(d, d_new, where=accept[:, None, None])
                np.copyto(lik, lik_new, where=accept)
                np.copyto(cls, cls_new, where=accept)
                np.copyto(bent_old, bent_new, where=accept[:, None])
                np.copyto(nb, nb_new, where=accept)
                if distinct is not None:
                    distinct = distinct | accept
        self.all_e, self.all_d, self.all_log_lik, self.all_insertable = e, d, lik, cls

    @property
    def _e_axes(self) -> np.ndarray:
        """(2,) 1 on the axes along which e varies (Σ > 0), 0 on those held at 0."""
        return (np.asarray(self.model.sigma_xy_m) > 0).astype(float)

    def _guided(
        self, n: int, guide: np.ndarray, rng: np.random.Generator, cdf: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """n draws of the guided proposal: with probability 1/2 from the prior, else from
        the prior with one pin j ~ guide forced bent (rho, direction from the bent prior).
        It jumps to the hypotheses the CoP points at (a bend on the pin that touched),
        which the local moves reach slowly. `cdf`: _GuideCdf(guide), when the caller has it."""
        e, d = self.model.sample(n, rng)
        forced = (rng.random(n) < 0.5).nonzero()[0]
        cdf = _GuideCdf(guide) if cdf is None else cdf
        j = np.searchsorted(cdf, rng.random(len(forced)), side="right")
        rho = rng.uniform(0.0, self.model.defects.rho_max_m, len(forced))
        angle = rng.uniform(0.0, 2.0 * np.pi, len(forced))
        d[forced, j] = np.stack([rho * np.cos(angle), rho * np.sin(angle)], axis=-1)
        return e, d

    def _log_guide_ratio(self, d: np.ndarray, guide: np.ndarray, bent: np.ndarray | None = None) -> np.ndarray:
        """log of the guided proposal's density over the prior's: 1/2 + 1/2 sum_j guide_j
        1[d_j bent] / p_bend (so an independence move's ratio is L' r / (L r')). `bent`
        (N, K): which pins of d are bent, when the caller has it."""
        bent = (d[..., 0] != 0.0) | (d[..., 1] != 0.0) if bent is None else bent
        log_r: np.ndarray = np.log(0.5 + 0.5 * (bent.astype(float) @ guide) / self.model.defects.p_bend)
        return log_r

    def _log_lik(
        self,
        e: np.ndarray,
        d: np.ndarray,
        failed_xy_m: np.ndarray,
        observations: list[ContactObservation | None],
        terms: _CopTerms | None = None,
    ) -> np.ndarray:
        """(N,) sum over failures of log p(failure, observation | e, d): -inf where a failed
        pose is feasible, plus the CoP log-density where there is an observation. All
        failures at once on (F, N, K) arrays. `terms`: the observations' constants
        (_cop_terms(observations)), when the caller evaluates the same history many times."""
        if len(failed_xy_m) == 0:
            return np.zeros(len(e))
        if self.model.yaw:  # tip k at (x, y) + R(theta)(p_k + d_k) against its hole e + R(phi) p_k
            p = self.nominal_pin_xy_m
            holes = e[:, None, :2] + rotate_xy(p[None], e[:, 2:3])  # (N, K, 2)
            turned = rotate_xy((p + d)[None], failed_xy_m[:, 2, None, None])  # (F, N, K, 2)
            dx = failed_xy_m[:, None, None, :2] + turned - holes[None]
            dx_x, dx_y = dx[..., 0], dx[..., 1]
        else:  # per axis, on contiguous (F, N, K) arrays: the same sums as on (F, N, K, 2)
            dx_x = failed_xy_m[:, 0, None, None] + (d[..., 0] - e[:, 0:1])
            dx_y = failed_xy_m[:, 1, None, None] + (d[..., 1] - e[:, 1:2])
        touching = dx_x * dx_x + dx_y * dx_y > self.model.delta_m * self.model.delta_m
        explained = cast(np.ndarray, _AnyAlongLast(touching).all(axis=0))
        if terms is None:
            terms = self._cop_terms(observations)
        if terms.seen is None or not explained.any():
            return np.where(explained, 0.0, -np.inf)
        # The CoP's density only where every failure is explained (elsewhere the sum is -inf
        # whatever it adds; every row's terms are its own, to the last bit), without a
        # gather when that is every row, on at least two rows: numpy's reductions over one
        # row take another path, whose last bits differ from the population's.
        seen = touching if terms.all_seen else touching[terms.seen]
        every_row = len(e) >= 2 and bool(explained.all())
        rows = slice(None) if every_row else _AtLeastTwo(explained.nonzero()[0])
        pin_xy_S = self.nominal_pin_xy_m + d[rows]  # (R, K, 2)
        loaded = seen[:, rows]
        if terms.tip_heights:
            loaded = FirstContacts(loaded, self.tip_height_m)
        ll = self._cop_log_density(pin_xy_S, loaded, terms)  # (F', R)
        total = ll[0]
        for term in ll[1:]:  # in failure order, as the sum over the population's axis 0
            total = total + term
        if every_row:
            return np.where(explained, 0.0 + total, -np.inf)
        out = np.where(explained, 0.0, -np.inf)
        out[rows] = out[rows] + total
        return out

    def _base_var(self, obs: ContactObservation) -> float:
        noise = CopNoiseStd_m(self.contact, obs.normal_force_N, obs.samples, self.lever_arm)
        return noise**2 + self.contact.model_error_m**2

    def _cop_log_density(self, pin_xy_S_m: np.ndarray, loaded: np.ndarray, terms: _CopTerms) -> np.ndarray:
        """(F', R) the CoP's log-density of each observed failure for tips pin_xy_S (R, K, 2)
        of which `loaded` (F', R, K) bear the load, one at least in every (failure, row):
        CopLogDensity(cop, base_var, *PredictedCop(pin_xy_S[None], loaded, contact)) to the
        last bit, in fewer calls (the same operations on the same operands, without their
        guards for a failure without a loaded tip)."""
        c = self.contact
        g_dot_p = pin_xy_S_m @ np.asarray(c.load_gradient_per_m, float)  # LoadWeights
        s = np.where(loaded, g_dot_p, -np.inf)
        top = s[..., 0].copy()
        for k in range(1, s.shape[-1]):
            np.maximum(top, s[..., k], out=top)
        # exp(s - top) of the loaded tips, 0 for the others, without exp(-inf) (slow)
        w = np.exp(np.subtract(g_dot_p, top[..., None], out=s), out=s)
        w = np.where(loaded, w, 0.0)
        w /= w.sum(axis=-1, keepdims=True)
        pin = pin_xy_S_m[None]
        # PredictedCop's mean, einsum("...k,...kj->...j", w, pin), per axis: numpy sums the
        # strided operand in pin order either way (the same bits), without the slow
        # broadcast over the failures.
        mean_x = np.einsum("...k,...k->...", w, pin[..., 0])
        mean_y = np.einsum("...k,...k->...", w, pin[..., 1])
        gap_x, gap_y = pin[..., 0] - mean_x[..., None], pin[..., 1] - mean_y[..., None]
        gap_x *= gap_x
        gap_y *= gap_y
        spread2 = np.einsum("...k,...k->...", w, np.add(gap_x, gap_y, out=gap_x))
        spread = np.sqrt(np.maximum(spread2, 0.0, out=spread2), out=spread2)
        spread *= c.spread_fraction  # CopLogDensity
        var = np.maximum(terms.base_var + spread * spread, 1e-16)
        cop_x, cop_y = terms.cop[..., 0] - mean_x, terms.cop[..., 1] - mean_y
        d2 = cop_x * cop_x + cop_y * cop_y
        eps = c.outlier_probability
        log_out = math.log(eps / terms.footprint_area_m2) if eps > 0 else -np.inf
        log_gauss = -0.5 * d2 / var - np.log(2.0 * np.pi * var)
        out: np.ndarray = np.logaddexp(math.log1p(-eps) + log_gauss, log_out)
        return out

    def _history_log_lik(self, e: np.ndarray, d: np.ndarray, terms: _CopTerms | None = None) -> np.ndarray:
        return self._log_lik(e, d, self.failed_xy_m, self.observations, terms)

    def _cop_terms(self, observations: list[ContactObservation | None]) -> _CopTerms:
        """The constants of the CoP terms of a history's likelihood."""
        seen = [i for i, obs in enumerate(observations) if obs is not None]
        if not seen:
            return _CopTerms(None, False, np.zeros((0, 1, 2)), np.zeros((0, 1)), self.footprint_area_m2)
        seen_obs = [obs for obs in observations if obs is not None]
        cop = np.array([obs.cop_xy_m for obs in seen_obs])[:, None, :]
        base_var = np.array([self._base_var(obs) for obs in seen_obs])[:, None]
        heights = self.tip_height_m is not None and bool(np.any(self.tip_height_m))
        return _CopTerms(seen, len(seen) == len(observations), cop, base_var, self.footprint_area_m2, heights)

    @functools.cached_property
    def _guide_scale_m(self) -> float:
        """Half the smallest spacing of the nominal pins, the guided move's Gaussian scale
        (1 mm for a single pin); once per posterior, its pins do not change."""
        P = np.asarray(self.nominal_pin_xy_m, float)
        gaps = np.linalg.norm(P[:, None] - P[None], axis=-1)
        return 0.5 * float(np.min(gaps[gaps > 0], initial=2e-3))

    def _guide_pins(self) -> np.ndarray | None:
        """(K,) probabilities of the pins a guided move bends: by the distance of their
        nominal tips from the observed CoPs (a Gaussian of half the smallest pin spacing),
        averaged over the failures with an observation; None without one."""
        cops = [obs.cop_xy_m for obs in self.observations if obs is not None]
        if not cops:
            return None
        P = self.nominal_pin_xy_m
        scale = self._guide_scale_m
        d2 = np.sum((np.array(cops)[:, None, :] - P[None]) ** 2, axis=-1)  # (F', K)
        w = np.exp(-0.5 * (d2 - d2.min(axis=1, keepdims=True)) / scale**2)
        if self.model.bendable is not None:  # a peg is never bent: the guide bends pins only
            w = w * self.model.bendable
            w = w[np.any(w > 0, axis=1)]
            if len(w) == 0:
                return None
        w /= w.sum(axis=1, keepdims=True)
        guide: np.ndarray = w.mean(axis=0)
        return guide

    def _publish(self) -> None:
        """The search's arrays from the insertable samples."""
        self._set_samples(self.all_e[self.all_insertable], self.all_d[self.all_insertable])
        self.exhausted = not bool(np.any(self.all_insertable))

    # --- what the policy reads -------------------------------------------------------------

    @property
    def insertable_probability(self) -> float:
        """P(the task is insertable | every failure so far); nan if nothing explains them."""
        if len(self.all_e) == 0:
            return math.nan
        n_ins = int(np.sum(self.all_insertable))
        n_non = len(self.all_insertable) - n_ins
        if n_non == 0 or n_ins == 0:
            return float(n_non == 0)
        w_ins, w_non = np.exp(-self._log_tilt(np.array([True, False])))
        return float(n_ins * w_ins / (n_ins * w_ins + n_non * w_non))

    @property
    def insertable_bayes_factor(self) -> float:
        """The history's Bayes factor for "insertable" against "not insertable": the
        posterior odds over the prior odds pi_I / pi_N, i.e. (n_I / n_N) f / (1 - f) with
        the tilted population (inf without non-insertable samples, 0 without insertable ones).
        Under the insertable class its reciprocal is a martingale, so the chance that it
        ever falls below a level L on an insertable task is at most L (Ville's inequality),
        whatever the prior odds of the part: the false give-up rate of `L` is L, on every part."""
        if len(self.all_e) == 0:
            return math.nan
        n_ins = int(np.sum(self.all_insertable))
        n_non = len(self.all_insertable) - n_ins
        if n_non == 0:
            return math.inf
        f = self.uninsertable_fraction
        return float(n_ins / n_non * f / (1.0 - f))

    def accept(self, wrench_G: np.ndarray, samples: int) -> ContactObservation | None:
        """The observation of a failure's wrench, or None (recorded in `rejected`)."""
        obs, why = AcceptObservation(
            self.contact, wrench_G, samples, self.lever_arm, self.nominal_pin_xy_m, self.model.defects.rho_max_m
        )
        if obs is None:
            self.rejected.append(why)
        return obs


class ContactPimPolicy(PimPolicy):
    """PIM whose failures carry the averaged wrench of the collision (report_failure's
    `wrench`, an AveragedWrench: [f; tau] in the sensor frame and the readings it
    averages). Gives up when the Bayes factor for "insertable" falls below
    give_up_bayes_factor (or P(insertable | history) below give_up_insertable_probability),
    after give_up_confirm_sweeps more MCMC sweeps have confirmed it. With
    give_up_evidence_samples > 0 both come from `evidence`, a second population
    conditioned on the same failures that never steers the search, once the search's own
    Bayes factor has fallen below give_up_evidence_start (before that, from the search's)."""

    posterior: ContactPosterior
    evidence: ContactPosterior  # the posterior itself, or the independent population

    def __init__(self, config: PimConfig, component: ComponentSpec, board: BoardSpec, defects: DefectModel):
        self.contact = config.contact
        self.give_up_insertable_probability = float(config.give_up_insertable_probability)
        self.give_up_bayes_factor = float(config.give_up_bayes_factor)
        self.give_up_confirm_sweeps = int(config.give_up_confirm_sweeps)
        self.give_up_recheck_factor = float(config.give_up_recheck_factor)
        self.evidence_start = max(float(config.give_up_evidence_start), self.give_up_bayes_factor)
        self._evidence_ready = True  # conditioned on every failure so far
        self._pending_observations: list[ContactObservation | None] = []
        super().__init__(config, component, board, defects)
        self.posterior = ContactPosterior.FromContactConfig(
            dataclasses.replace(config, num_move_sweeps=config.contact_move_sweeps),
            self.contact,
            component,
            board,
            defects,
            config.uninsertable_sample_fraction,
        )
        self.evidence = self.posterior
        if config.give_up_evidence_samples > 0:
            self.evidence = dataclasses.replace(
                self.posterior, num_samples=int(config.give_up_evidence_samples), observations=[], rejected=[]
            )
            self.evidence.model = dataclasses.replace(self.posterior.model)  # Σ may be updated online
        self._evidence_rng = np.random.default_rng(0)
        self.reset(0)

    def reset(self, seed: int) -> None:
        self._pending_observations = []
        super().reset(seed)
        if getattr(self, "evidence", self.posterior) is not self.posterior:  # (the base's __init__ resets first)
            self.evidence.model.sigma_xy_m = self.posterior.model.sigma_xy_m
            self.evidence.move_step_m = self.posterior.move_step_m
            self._evidence_rng = np.random.default_rng([seed, 1])  # its own stream: independent of the search's
            self.evidence.reset(self._evidence_rng)
            self._evidence_ready = False

    def report_failure(self, xy_m: np.ndarray, wrench: AveragedWrench | None = None) -> None:
        """A failure at xy; its wrench is checked at once (a rejected one leaves the
        failure as pass/fail, see ContactPosterior.rejected)."""
        super().report_failure(xy_m)
        obs = None if wrench is None else self.posterior.accept(wrench.wrench_G, wrench.readings(self.contact))
        if wrench is None:
            self.posterior.rejected.append("no wrench")
        self._pending_observations.append(obs)

    def _condition_on_pending(self) -> None:
        if self._pending_failures_m:
            failed = np.array(self._pending_failures_m)
            post, ev = self.posterior, self.evidence
            post.condition_contact(failed, list(self._pending_observations), self.rng)
            if ev is not post:
                if self._evidence_ready:
                    ev.condition_contact(failed, list(self._pending_observations), self._evidence_rng)
                elif post.exhausted or not post.insertable_bayes_factor >= self.evidence_start:
                    # The whole history at once: the same draws, in the same order, as failure by failure.
                    ev.condition_contact(post.failed_xy_m.copy(), list(post.observations), self._evidence_rng)
                    self._evidence_ready = True
                if self._evidence_ready and post.exhausted and not ev.exhausted:
                    self._refill_search()
            self._pending_failures_m, self._pending_observations = [], []

    @property
    def give_up_population(self) -> ContactPosterior:
        """The population the give-up and P(insertable) read: the evidence population once
        it has started, the search's before."""
        return self.evidence if self._evidence_ready else self.posterior

    def _refill_search(self) -> None:
        """The search's population from the evidence's (draws from the same posterior),
        when the search's has no insertable sample left: num_samples of its insertable
        samples, and of its non-insertable ones the tilt's share."""
        post, ev = self.posterior, self.evidence
        ins, non = np.flatnonzero(ev.all_insertable), np.flatnonzero(~ev.all_insertable)
        f = post.uninsertable_fraction
        n_non = round(post.num_samples * f / (1.0 - f)) if len(non) else 0
        keep = np.concatenate([self.rng.choice(ins, post.num_samples), self.rng.choice(non, n_non)])
        post.all_e, post.all_d = ev.all_e[keep].copy(), ev.all_d[keep].copy()
        post.all_log_lik, post.all_insertable = ev.all_log_lik[keep].copy(), ev.all_insertable[keep].copy()
        post._publish()

    @property
    def insertable_probability(self) -> float:
        self._condition_on_pending()
        return float(self.give_up_population.insertable_probability)

    @property
    def insertable_bayes_factor(self) -> float:
        """The Bayes factor the give-up reads."""
        self._condition_on_pending()
        return float(self.give_up_population.insertable_bayes_factor)

    def _gives_up(self) -> bool:
        """Whether the evidence says give up: P(insertable) below its level or the Bayes
        factor below its level (nothing explaining the history counts as both)."""
        post = self.give_up_population
        if post.exhausted or self.posterior.exhausted:
            return True
        p_ins, bf = post.insertable_probability, post.insertable_bayes_factor
        return not (p_ins >= self.give_up_insertable_probability and bf >= self.give_up_bayes_factor)

    def propose(self) -> Proposal:
        self._condition_on_pending()
        post = self.give_up_population
        rng = self.rng if post is self.posterior else self._evidence_rng
        if self._gives_up() and self.give_up_confirm_sweeps > 0 and len(post.failed_xy_m) and len(post.all_e):
            # The estimate rests on the few insertable samples left: before acting on it,
            # more sweeps of the kernel look again for insertable explanations.
            post._move(rng, self.give_up_confirm_sweeps)
            post._publish()
            if self.posterior.exhausted and not post.exhausted:
                self._refill_search()
        if self._gives_up() and self.give_up_recheck_factor > 0 and len(post.failed_xy_m):
            # A second, independent estimate from a fresh population recheck_factor times
            # larger, conditioned on the whole history: give up only if it agrees (the
            # first one's Monte Carlo error, looked at after every failure, errs low).
            fresh = dataclasses.replace(
                post, num_samples=int(round(self.give_up_recheck_factor * post.num_samples)), observations=[], rejected=[]
            )
            fresh.reset(rng)
            fresh.condition_contact(post.failed_xy_m.copy(), list(post.observations), rng)
            if not fresh.insertable_bayes_factor < self.give_up_bayes_factor:
                fresh.num_samples = post.num_samples
                keep = rng.choice(len(fresh.all_e), size=min(len(fresh.all_e), len(post.all_e)), replace=False)
                post.all_e, post.all_d = fresh.all_e[keep], fresh.all_d[keep]
                post.all_log_lik, post.all_insertable = fresh.all_log_lik[keep], fresh.all_insertable[keep]
                post.uninsertable_fraction = fresh.uninsertable_fraction
                post._publish()
        p_ins = post.insertable_probability
        if self._gives_up():
            return Proposal(np.zeros(2), 0.0, True, 0.0 if math.isnan(p_ins) else p_ins)
        pose, p = self._maximize()
        nominal = np.zeros(len(pose))
        ok = self.posterior.model.feasible(np.array([pose, nominal]), self.posterior.tip_offsets_m)
        if self._nominal_is_as_good(ok[0], ok[1]):
            pose, p = nominal, float(np.mean(ok[1]))
        return PoseProposal(pose, p * p_ins, False, p_ins)

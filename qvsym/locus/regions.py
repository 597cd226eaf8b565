"""The regions that bifurcation loci bound in the box of their two parameters.

The loci of one kind cut the box into faces. A locus that runs from edge to edge is a chord of
the box; a closed locus is a face of its own. Crossing a fold locus adds or removes two periodic
solutions, crossing a period-doubling or Neimark-Sacker locus makes the period-1 orbit unstable
or stable again, so the region of a kind (three solutions, period-2, quasi-periodic) is the
union of the faces that hold the ``inside`` point of one of their loci (a point taken from the
single curve the locus started on).

A face is traced by walking: along a chord, then along the edge of the box, always turning the
same way, to the next chord end, along that chord, and so on until the walk is back where it
started. Work is done in the unit square (the box scaled to [0, 1]^2).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["regions", "polygon_contains", "perimeter"]

_CORNERS = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]


def perimeter(u, v, eps=1e-9):
    """Position of (u, v) on the edge of the unit square, counter-clockwise from (0, 0): a number
    in [0, 4), or None when the point is not on the edge."""
    if abs(v) <= eps:
        return u % 4
    if abs(u - 1) <= eps:
        return 1 + v
    if abs(v - 1) <= eps:
        return 3 - u
    if abs(u) <= eps:
        return (4 - v) % 4
    return None


def _corners_between(s_from, s_to, step):
    """The corners passed walking the edge from s_from to s_to (step +1: counter-clockwise)."""
    span = (s_to - s_from) % 4 if step > 0 else (s_from - s_to) % 4
    out = []
    k = math.floor(s_from) + 1 if step > 0 else math.ceil(s_from) - 1
    while (k - s_from if step > 0 else s_from - k) < span - 1e-12:
        out.append(_CORNERS[k % 4])
        k += step
    return out


def polygon_contains(poly, x, y):
    """Even-odd rule: is the point (x, y) inside the polygon ``poly`` (K, 2)?"""
    px, py = poly[:, 0], poly[:, 1]
    qx, qy = np.roll(px, -1), np.roll(py, -1)
    crosses = ((py > y) != (qy > y)) & (x < px + (y - py) * (qx - px) / np.where(qy != py, qy - py, 1.0))
    return bool(np.count_nonzero(crosses) % 2)


def _face(chords, ends, first, step):
    """The face to one side of chord ``first``: (polygon (K, 2), indices of its chords), or None."""
    parts, used = [chords[first]], [first]
    s = ends[first][1]
    for _ in range(2 * len(chords) + 1):
        dist = [((t - s) % 4 if step > 0 else (s - t) % 4, j, end) for j, e in enumerate(ends)
                for end, t in enumerate(e)]
        d, j, end = min((x for x in dist if x[0] > 1e-12), default=(None, None, None))
        if d is None:
            return None
        corners = _corners_between(s, ends[j][end], step)
        if corners:
            parts.append(np.array(corners))
        if (j, end) == (first, 0):
            return np.vstack(parts), used
        parts.append(chords[j] if end == 0 else chords[j][::-1])
        used.append(j)
        s = ends[j][1 - end]
    return None


def regions(loci, ranges):
    """The regions that ``loci`` bound: a list of (kind, polygon (K, 2) in the two parameters).

    Parameters
    ----------
    loci : list of Locus
        Loci with ``a``, ``b``, ``kind``, ``closed`` and ``inside`` (and ``valid``: a region
        bounded by a locus with any invalid point, outside the validity of the truncation or
        the amplitude limit, is left out).
    ranges : ((float, float), (float, float))
        The box.
    """
    (alo, ahi), (blo, bhi) = ranges
    wa, wb = ahi - alo, bhi - blo
    out = []
    for kind in dict.fromkeys(c.kind for c in loci):
        chords, ends, insides, doubtful = [], [], [], []
        for c in loci:
            if c.kind != kind or len(c) < 2:
                continue
            uv = np.column_stack([(np.asarray(c.a) - alo) / wa, (np.asarray(c.b) - blo) / wb])
            invalid = getattr(c, "valid", None) is not None and not np.all(c.valid)
            if c.closed:
                if not invalid:
                    out.append((kind, np.column_stack([c.a, c.b])))
                continue
            s0, s1 = perimeter(*uv[0]), perimeter(*uv[-1])
            if s0 is None or s1 is None:
                continue  # a locus that ends inside the box bounds nothing certain
            chords.append(uv)
            doubtful.append(invalid)
            ends.append((s0, s1))
            insides.append(None if c.inside is None else ((c.inside[0] - alo) / wa, (c.inside[1] - blo) / wb))
        seen = set()
        for i, inside in enumerate(insides):
            if inside is None:
                continue
            for step in (1, -1):
                face = _face(chords, ends, i, step)
                if face is not None and polygon_contains(face[0], *inside):
                    key = frozenset(face[1])
                    if any(doubtful[j] for j in face[1]):
                        break   # bounded by a locus with points outside the validity of H: not drawn
                    if key not in seen:
                        seen.add(key)
                        poly = face[0]
                        out.append((kind, np.column_stack([alo + poly[:, 0] * wa, blo + poly[:, 1] * wb])))
                    break
    return out

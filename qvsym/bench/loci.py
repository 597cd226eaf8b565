"""Bench group "loci": one fold locus against the frequency responses that sampling it would take.

Case: the jump region of quarter-vehicle (H = 5) in (w, me), w 5 .. 14 rad/s, me 0.7 .. 2.5 kg m,
bounded by one fold locus through the cusp. The locus (with the frequency response it starts
from) is timed. Its accuracy is the largest gap, at fixed me, between its polyline and a dense
reference locus (steps ten times smaller). Sampling the same curve with single frequency
responses at K evenly spaced values of me from the cusp to the top (each response locating
both folds exactly) gives a polyline whose gap is computed the same way; K is the smallest
count that is as accurate as the locus. The baseline is K times the time of one response
(the mean of three measured in this run), ratio = baseline / locus time.
"""

from __future__ import annotations

import time

import numpy as np

from . import Row

BOX = {"omega": (5.0, 14.0), "me": (0.7, 2.5)}


def _branches(locus):
    """The two branches of a fold locus through its cusp (the point of smallest me), each as
    (me increasing, w)."""
    i = int(np.argmin(locus.b))
    out = []
    for sl in (slice(i, None, -1), slice(i, None)):
        me, w = locus.b[sl], locus.a[sl]
        order = np.argsort(me, kind="stable")
        out.append((me[order], w[order]))
    return out


def _gap(coarse, reference):
    """Largest |w| gap at fixed me between a polyline (me, w) and the reference branch."""
    me_r, w_r = reference
    inside = (me_r >= coarse[0][0]) & (me_r <= coarse[0][-1])
    return float(np.max(np.abs(np.interp(me_r[inside], *coarse) - w_r[inside])))


def _sampled_gap(K, reference, me_lo, me_hi):
    """Gap of the polylines through K evenly spaced me values (exact points of the reference;
    a branch that leaves the box below me_hi is sampled where it exists)."""
    me = np.linspace(me_lo, me_hi, K)
    gaps = []
    for ref in reference:
        m = me[(me >= ref[0][0]) & (me <= ref[0][-1])]
        if m.size >= 2:
            gaps.append(_gap((m, np.interp(m, *ref)), ref))
    return max(gaps)


def _equal_accuracy_count(target, reference, me_lo, me_hi):
    """Smallest K whose sampled gap is at most ``target`` (doubling, then bisection)."""
    hi = 4
    while _sampled_gap(hi, reference, me_lo, me_hi) > target:
        hi *= 2
        if hi > 1 << 16:
            return hi
    lo = hi // 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if _sampled_gap(mid, reference, me_lo, me_hi) <= target else (mid, hi)
    return hi


def run(quick=False):
    import qvsym
    from qvsym.locus.loci import loci

    model = qvsym.load_model("quarter-vehicle")
    H = 5

    def one_locus(max_step=None):
        start = qvsym.frc(model.with_params(me=1.0), omega=BOX["omega"], harmonics=H, stability=False)
        return loci(model, omega=BOX["omega"], param={"me": BOX["me"]}, harmonics=H, start=start, max_step=max_step)

    one_locus()  # warm the module imports
    t0 = time.perf_counter()
    result = one_locus()
    t_locus = time.perf_counter() - t0
    (locus,) = result.of_kind("fold")
    (dense,) = one_locus(max_step=0.002).of_kind("fold")
    reference = _branches(dense)
    me_cusp, me_top = float(np.min(dense.b)), BOX["me"][1]
    gap = max(_gap(b, ref) for b, ref in zip(_branches(locus), reference))
    K = _equal_accuracy_count(gap, reference, me_cusp, me_top)
    times = []
    for me in ((1.7,) if quick else (1.2, 1.7, 2.2)):
        t0 = time.perf_counter()
        qvsym.frc(model.with_params(me=me), omega=BOX["omega"], harmonics=H, stability=False, direction=-1)
        times.append(time.perf_counter() - t0)
    t_frc = float(np.mean(times))
    extra = {"locus_points": len(locus), "locus_gap_rad_s": gap, "frc_count_equal_accuracy": K,
             "frc_seconds_each": round(t_frc, 4), "cusp_me": round(me_cusp, 6),
             "note": "baseline = K x the measured time of one frequency response (K responses are not all run)"}
    return [Row("loci", "quarter-vehicle H=5 fold locus (w 5-14, me 0.7-2.5) vs frequency responses sampling it",
                t_locus, "s", K * t_frc, f"{K} frequency responses at equal accuracy", K * t_frc / t_locus, extra)]

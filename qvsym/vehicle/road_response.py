"""Time-domain response of a car on a road: ``road_response(model, profile, speed, duration)``.

Every model input ``[inputs]`` is driven by a road profile at speed V instead of its
expression: the wheel i at distance d_i behind the front axle (:func:`~qvsym.vehicle.road_model.wheel_layout`)
sees its track at s_i(t) = s_start + d_max - d_i + V t, so a rear wheel sees what the front
wheel saw (a + b) / V earlier, with no delay written by the user. The run

1. starts from the static equilibrium of the model with the inputs at their values at t = 0
   (Newton on the static equations, :func:`~qvsym.vehicle.road_model.static_equilibrium`);
2. integrates on the compiled road kernel (:mod:`qvsym.vehicle.road_kernel`; Newmark average
   acceleration, one Newton solve per step, no Python per step) for ``settle + duration``;
3. drops the first ``settle`` seconds from every statistic (default on a periodic, random road:
   the time the slowest free transient of the linearised car takes to decay 1000 times,
   ln(1000) / min(-Re s); on a finite profile (obstacles, measurements) 0: the run and the
   statistics start at the profile's start).

**Random roads.** Given a class letter, a periodic ISO 8608 profile of period V x duration is
synthesised per seed (:meth:`~qvsym.road.profile.RoadProfile.iso8608`) and the statistics
window is exactly one period of it under every wheel (s_start = -V settle), sampled at whole
steps: for a linear car the mean square over the window is then the trapezoid rule of the
spectral integral whatever the phases (no statistical error; the remaining difference from the
exact answer of :func:`~qvsym.vehicle.road_spectral.road_spectral` is the Newmark period error,
about (pi f dt)^2 / 3 at frequency f).

**Time step.** Default dt = 1 / (20 f_top), f_top the larger of n_max V (the top of the
road's band) and the highest natural frequency of the linearised car, so that Newmark errs by
less than 0.8 % in period at f_top. A step that cannot represent the band (dt >= 1 / (2 n_max V))
is refused; fewer than 10 steps per period of n_max V or of the highest mode is warned about in
``messages``. The batch (speeds x seeds) shares one step and one duration.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import InputError
from qvsym.results import COMPLETE, FAILED, PARTIAL, StatusMixin, status_fields
from qvsym.road.checks import positive
from qvsym.road.profile import RoadProfile

__all__ = ["road_response", "RoadResponse", "STEPS_PER_PERIOD", "MIN_STEPS", "RoadSetup", "prepare_road"]

log = logging.getLogger(__name__)

#: default steps per period of the highest frequency that matters (0.8 % Newmark period error)
STEPS_PER_PERIOD = 20
#: fewer steps per period than this is warned about (3.3 % period error)
MIN_STEPS = 10
#: largest stored history (GB)
MAX_STORE_GB = 2.0


def _speeds(speed):
    a = np.atleast_1d(np.asarray(speed, dtype=float)) if not isinstance(speed, str) else None
    if a is None or a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise InputError(f"speed must be a positive number or a list of them (m/s), got {speed!r}")
    return a


def _seeds(seed):
    a = np.atleast_1d(np.asarray(seed))
    if a.ndim != 1 or a.size == 0 or a.dtype.kind not in "iu" or np.any(a < 0):
        raise InputError(f"seed must be a whole number >= 0 or a list of them, got {seed!r}")
    return [int(s) for s in a]


@dataclass(frozen=True)
class RoadSetup:
    """Everything a batch of road runs needs besides the engine (:func:`prepare_road`)."""

    rm: object
    lin: object
    p: np.ndarray
    speeds: np.ndarray
    seeds: list
    tracks: list            # per member: {"left": RoadProfile, "right": RoadProfile}
    dt: float
    n_settle: int
    n_window: int
    s0: np.ndarray          # (NI, B)
    omega: float
    road_class: str
    messages: list


def _member_tracks(profile, rm, speeds, seeds, duration, track_width, coherence, waviness, band):
    """The track profiles of every member (speed-major, then seed)."""
    needed = {w.track for w in rm.wheels}
    if isinstance(profile, str):
        out = []
        for V in speeds:
            for seed in seeds:
                L = V * duration
                if "right" in needed:
                    tw = _track_width(rm, track_width) if coherence == "isotropic" else 1.0
                    left, right = RoadProfile.iso8608_tracks(profile, L, track_width=tw, seed=seed,
                                                             coherence_model=coherence, waviness=waviness, band=band)
                    out.append({"left": left, "right": right})
                else:
                    out.append({"left": RoadProfile.iso8608(profile, L, seed=seed, waviness=waviness, band=band)})
        return out
    if len(seeds) > 1:
        raise InputError("several seeds need a random road given by its class letter; this profile is fixed")
    if isinstance(profile, RoadProfile):
        tracks = {"left": profile, "right": profile}
    elif isinstance(profile, dict):
        tracks = dict(profile)
    elif isinstance(profile, (tuple, list)) and len(profile) == 2:
        tracks = {"left": profile[0], "right": profile[1]}
    else:
        raise InputError("profile must be an ISO 8608 class letter (A-H), a RoadProfile, or a (left, right) pair")
    for side in needed:
        if not isinstance(tracks.get(side), RoadProfile):
            raise InputError(f"the model has a wheel on the {side} track; give a RoadProfile for it")
    return [tracks for _ in speeds]


def _track_width(rm, track_width):
    if track_width is not None:
        return positive(track_width, "track_width", "m")
    tw = rm.model.params.get("tw")
    if tw is None:
        raise InputError("correlated left and right tracks need the track width: pass track_width=... (m) or "
                         "declare the model parameter tw")
    return positive(tw, "the model's track width tw", "m")


def _time_step(dt, lin, tracks, speeds, duration, messages):
    """The checked batch step (dividing ``duration`` into whole steps)."""
    n_top = max(max(p.band[1] for p in member.values()) for member in tracks)
    f_road = n_top * float(np.max(speeds))
    f_modes = float(np.max(lin.natural_frequencies())) if lin.M.size else 0.0
    f_top = max(f_road, f_modes)
    if dt is None:
        if not f_top > 0:
            raise InputError("neither the road nor the car sets a frequency scale: give dt (s)")
        dt = 1.0 / (STEPS_PER_PERIOD * f_top)
    else:
        dt = positive(dt, "dt", "s")
        if f_road > 0 and dt >= 1.0 / (2 * f_road):
            raise InputError(f"dt = {dt:g} s cannot resolve the road band: its top {n_top:g} cycles/m at "
                             f"{np.max(speeds):g} m/s is {f_road:g} Hz, which needs dt < {1 / (2 * f_road):g} s "
                             f"(default {1 / (STEPS_PER_PERIOD * f_top):g} s)")
        for what, f in (("the road band's top", f_road), ("the highest natural frequency", f_modes)):
            if f > 0 and dt * f > 1.0 / MIN_STEPS:
                messages.append(f"dt = {dt:g} s gives {1 / (dt * f):.1f} steps per period of {what} ({f:.3g} Hz); "
                                f"Newmark loses accuracy below {MIN_STEPS}: use dt <= {1 / (MIN_STEPS * f):.3g} s")
                log.warning("qvsym: %s", messages[-1])
    n_window = max(int(math.ceil(duration / dt - 1e-9)), 2)
    return duration / n_window, n_window


# long: the checks and the per-member set-up of a batch, in the order the docstring states them
def prepare_road(model, profile, speed, duration, *, seed=0, dt=None, settle=None, wheels=None, params=None,
                 track_width=None, coherence="isotropic", omega=0.0, waviness=2.0, band=None) -> RoadSetup:
    """Check the arguments of :func:`road_response` and build the batch (speed-major, then seed)."""
    from qvsym.road.iso8608 import DEFAULT_BAND
    from qvsym.vehicle.road_model import linearize, road_model

    rm = road_model(model, wheels)
    p = rm.parameters(params)
    speeds, seeds = _speeds(speed), _seeds(seed)
    duration = positive(duration, "duration", "s")
    omega = float(omega)
    lin = linearize(rm, p, omega=omega)
    messages = []
    tracks = _member_tracks(profile, rm, speeds, seeds, duration, track_width, coherence, waviness,
                            DEFAULT_BAND if band is None else band)
    periodic = all(member[w.track].periodic for member in tracks for w in rm.wheels)
    if settle is None and not periodic:
        settle = 0.0   # a finite profile: the run starts at its start, the statistics too
    if settle is None:
        settle = lin.settling_time()
        if not math.isfinite(settle):
            raise InputError("the linearised car has an undamped or unstable mode, so it never settles: pass "
                             "settle=... (s), the time to drop before the statistics")
    else:
        settle = float(settle)
        if not (math.isfinite(settle) and settle >= 0):
            raise InputError(f"settle must be a time >= 0 (s), got {settle!r}")
    dt, n_window = _time_step(dt, lin, tracks, speeds, duration, messages)
    n_settle = int(math.ceil(settle / dt - 1e-9))
    offsets = np.array([w.offset for w in rm.wheels])
    d_max = float(np.max(offsets))
    B = len(tracks)
    V = np.repeat(speeds, len(tracks) // speeds.size)
    s0 = np.empty((rm.n_inputs, B))
    for b, member in enumerate(tracks):
        start = -V[b] * n_settle * dt if periodic else 0.0
        s0[:, b] = start + d_max - offsets
        for i, w in enumerate(rm.wheels):
            prof = member[w.track]
            end = s0[i, b] + V[b] * (n_settle + n_window) * dt
            if not prof.periodic and end > prof.length * (1 + 1e-12):
                raise InputError(f"the profile {prof.name!r} is {prof.length:g} m long, too short for "
                                 f"{(n_settle + n_window) * dt:g} s at {V[b]:g} m/s (settling {n_settle * dt:g} s "
                                 f"included): wheel {w.input!r} needs {end:g} m")
    member_seeds = [s for _ in speeds for s in seeds] if isinstance(profile, str) else [None] * B
    return RoadSetup(rm=rm, lin=lin, p=p, speeds=V, seeds=member_seeds,
                     tracks=tracks, dt=dt, n_settle=n_settle, n_window=n_window, s0=s0, omega=omega,
                     road_class=profile.upper() if isinstance(profile, str) else "", messages=messages)


def _batch_arrays(setup):
    """(Z, Zs (NT, G, B), ds, ng, periodic (B,), track (NI,)) of the members' track profiles."""
    names = ["left", "right"]
    used = sorted({w.track for w in setup.rm.wheels}, key=names.index)
    B = len(setup.tracks)
    G = max(member[t].z.shape[0] for member in setup.tracks for t in used)
    Z = np.zeros((len(used), G, B))
    Zs = np.zeros((len(used), G, B))
    ds, ng, periodic = np.empty(B), np.empty(B, dtype=np.int64), np.empty(B, dtype=np.int64)
    for b, member in enumerate(setup.tracks):
        grids = {member[t].ds for t in used}
        sizes = {member[t].z.shape[0] for t in used}
        kinds = {member[t].periodic for t in used}
        if len(grids) > 1 or len(sizes) > 1 or len(kinds) > 1:
            raise InputError("the left and right profiles must share one grid (step, length, periodicity); "
                             "make them with RoadProfile.iso8608_tracks or resample one on the other's grid")
        for k, t in enumerate(used):
            prof = member[t]
            Z[k, :prof.z.shape[0], b] = prof.z
            Zs[k, :prof.z.shape[0], b] = prof.slope
        ds[b], ng[b], periodic[b] = grids.pop(), sizes.pop(), int(kinds.pop())
    track = np.array([used.index(w.track) for w in setup.rm.wheels], dtype=np.int64)
    return Z, Zs, ds, ng, periodic, track


def _initial_states(setup):
    """Static equilibria with the inputs at their t = 0 values, (n, B)."""
    from qvsym.vehicle.road_model import static_equilibrium

    n = setup.rm.model.n_dof
    q0 = np.empty((n, len(setup.tracks)))
    for b, member in enumerate(setup.tracks):
        y0 = [float(member[w.track].elevation(setup.s0[i, b] % member[w.track].length
                                              if member[w.track].periodic else setup.s0[i, b]))
              for i, w in enumerate(setup.rm.wheels)]
        q0[:, b] = static_equilibrium(setup.rm, setup.p, y0, omega=setup.omega)
    return q0


def _run(setup, backend, parallel, decimate, tol, max_iter, bound, beta, gamma, progress):
    from qvsym.vehicle.road_kernel import road_kernel, run_road_kernel, run_road_numpy

    rm = setup.rm
    B = len(setup.tracks)
    Z, Zs, ds, ng, periodic, track = _batch_arrays(setup)
    q0 = _initial_states(setup)
    nsteps = setup.n_settle + setup.n_window
    args = dict(q0=q0, v0=np.zeros_like(q0), p=np.repeat(setup.p[:, None], B, axis=1), dt=np.full(B, setup.dt),
                nsteps=np.full(B, nsteps, dtype=np.int64), speed=setup.speeds, s0=setup.s0, track=track, Z=Z, Zs=Zs,
                ds=ds, ng=ng, periodic=periodic, slots=rm.slots, omega=np.full(B, setup.omega), beta=beta,
                gamma=gamma, bound=bound, tol=tol, max_iter=max_iter, decimate=decimate)
    if backend not in ("auto", "numba", "numpy"):
        raise InputError(f"unknown backend {backend!r}: use 'auto', 'numba' or 'numpy'")
    if backend != "numpy":
        kernel, why = road_kernel(rm.variant, rm.tm, parallel=parallel)
        if kernel is not None:
            return run_road_kernel(kernel, rm.tm, **args), "numba", q0
        if backend == "numba":
            raise InputError(f"the numba road kernel is unavailable: {why}; use backend='numpy'")
        setup.messages.append(f"numpy engine used (slow): {why}")
    return run_road_numpy(rm.tm, progress=progress, **args), "numpy", q0


def road_response(model, profile="C", speed=20.0, duration=300.0, *, seed=0, dt=None, settle=None, wheels=None,
                  params=None, track_width=None, coherence="isotropic", omega=0.0, decimate=1, backend="auto",
                  parallel=False, tol=1e-10, max_iter=20, bound=None, beta=0.25, gamma=0.5, waviness=2.0, band=None,
                  progress=False) -> "RoadResponse":
    """Simulate ``model`` driven by a road at ``speed`` (module docstring).

    Parameters
    ----------
    model : Model or str
        A model with road inputs (preset name, .toml path or Model).
    profile : str, RoadProfile, (RoadProfile, RoadProfile) or dict
        An ISO 8608 class letter "A".."H" (synthesised per seed), one profile for every wheel,
        or the (left, right) tracks.
    speed : float or sequence of float
        Vehicle speed(s) (m/s).
    duration : float
        Length of the statistics window (s), after ``settle``.
    seed : int or sequence of int
        Seeds of the random roads (class letters only). Members run speed-major, then seed.
    dt : float, optional
        Time step (s); default and checks in the module docstring.
    settle : float, optional
        Time dropped before the statistics (s); default the linear settling time on periodic
        (random) roads, 0 on finite profiles.
    wheels : dict, optional
        input name -> (track, offset m) where the layout is not to be inferred.
    params : dict, optional
        Parameter overrides (name -> value).
    track_width : float, optional
        Distance between the tracks (m) for correlated random tracks (default: the model's ``tw``).
    coherence : {"isotropic", "independent", "identical"}
        Model of the left/right coherence of random tracks.
    omega : float
        Exciter frequency (rad/s) of the model's own [forces], if any (0: constant loads).
    decimate : int
        Keep every ``decimate``-th step of the history (the statistics use what is kept).
    backend : {"auto", "numba", "numpy"}
    parallel : bool
        Spread the members over the cores (numba threads).
    tol, max_iter, bound, beta, gamma :
        Newton tolerance and iteration limit, divergence bound on |q| (default 1e6), Newmark parameters.
    waviness, band :
        Of the synthesised ISO 8608 roads (defaults 2 and 0.011-2.83 cycles/m).
    progress : bool
        Progress bar of the numpy engine.
    """
    decimate = int(decimate)
    if decimate < 1:
        raise InputError(f"decimate must be a whole number >= 1, got {decimate}")
    if not (0 < float(beta) <= 0.5) or float(gamma) < 0.5:
        raise InputError(f"Newmark needs 0 < beta <= 1/2 and gamma >= 1/2, got beta={beta}, gamma={gamma}")
    setup = prepare_road(model, profile, speed, duration, seed=seed, dt=dt, settle=settle, wheels=wheels,
                         params=params, track_width=track_width, coherence=coherence, omega=omega, waviness=waviness,
                         band=band)
    B, n, NO = len(setup.tracks), setup.rm.model.n_dof, len(setup.rm.model.output_names)
    stored = ((setup.n_settle + setup.n_window) // decimate + 1) * B * (2 * n + NO + 2 * setup.rm.n_inputs) * 8
    if stored > MAX_STORE_GB * 1e9:
        raise InputError(f"the history of {B} run(s) needs {stored / 1e9:.1f} GB; raise decimate, shorten the "
                         "duration or run fewer members at once (the speed x class study keeps statistics only)")
    raw, engine, q0 = _run(setup, backend, parallel, decimate, tol, max_iter, 1e6 if bound is None else float(bound),
                           float(beta), float(gamma), progress)
    return _assemble(setup, raw, engine, q0, decimate)


def _assemble(setup, raw, engine, q0, decimate):
    from qvsym.vehicle.road_kernel import REASONS

    rm = setup.rm
    n, S, B = raw["q"].shape
    t = np.arange(S) * setup.dt * decimate
    inputs = raw["inputs"]  # (NI, 3, S, B): y, y', y'' as the kernel wrote them
    outputs = np.full((len(rm.model.output_names), S, B), np.nan)
    if rm.model.output_names:
        pb = np.repeat(setup.p[:, None], S, axis=1)   # one (P, S) block; only the input rows change
        for b in range(B):
            for i in range(rm.n_inputs):
                pb[rm.slots[i]] = inputs[i, :, :, b]
            outputs[:, :, b] = np.asarray(rm.tm.output_values(raw["q"][:, :, b], raw["qd"][:, :, b], t,
                                                              setup.omega, pb), dtype=float).reshape(-1, S)
    messages = list(setup.messages)
    for b in np.flatnonzero(raw["fail_step"] >= 0):
        s = int(raw["fail_step"][b])
        messages.append(f"member {b} (speed {setup.speeds[b]:g} m/s) diverged at t = {s * setup.dt:.6g} s: "
                        f"{REASONS[int(raw['failure'][b])]}")
        outputs[:, t >= s * setup.dt, b] = np.nan
    return RoadResponse(model=rm.model, wheels=rm.wheels, speed=setup.speeds, seed=np.array(
        [s if s is not None else -1 for s in setup.seeds]), road_class=setup.road_class, dt=setup.dt * decimate,
        settle=setup.n_settle * setup.dt, duration=setup.n_window * setup.dt, t=t, q=raw["q"], qd=raw["qd"],
        inputs=inputs[:, 0], outputs=outputs, q0=q0, diverged=raw["fail_step"] >= 0,
        newton_iterations=int(np.sum(raw["iterations"])), steps=int((setup.n_settle + setup.n_window) * B),
        backend=engine, settling_time=setup.lin.settling_time(), natural_frequencies=setup.lin.natural_frequencies(),
        profiles=[{k: v.to_json() for k, v in m.items()} for m in setup.tracks], messages=messages)


@dataclass(frozen=True)
class RoadResponse(StatusMixin):
    """Result of :func:`road_response`: B members (speed-major, then seed).

    Attributes
    ----------
    model : Model
    wheels : tuple of Wheel
    speed : ndarray (B,)
        Speed of each member (m/s).
    seed : ndarray (B,)
        Seed of each member's random road (-1 for a given profile).
    road_class : str
        ISO class of the synthesised roads ("" for a given profile).
    dt : float
        Step of the stored samples (s).
    settle, duration : float
        Time dropped before the statistics, and the statistics window (s).
    t : ndarray (S,)
        Times of the stored samples from 0 (s).
    q, qd : ndarray (n, S, B)
        Coordinates and velocities.
    inputs : ndarray (NI, S, B)
        The road under each wheel (m).
    outputs : ndarray (NO, S, B)
        Every output of the model (NaN after a divergence).
    q0 : ndarray (n, B)
        The static equilibrium each member started from.
    diverged : ndarray of bool (B,)
    settling_time : float
        ln(1000) / min(-Re s) of the linearised car (s).
    natural_frequencies : ndarray
        Undamped natural frequencies of the linearised car (Hz).
    backend : str
        "numba" or "numpy".
    messages : list of str
        Divergences, warnings on the step, the engine used.
    """

    model: object = field(repr=False)
    wheels: tuple
    speed: np.ndarray
    seed: np.ndarray
    road_class: str
    dt: float
    settle: float
    duration: float
    t: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    qd: np.ndarray = field(repr=False)
    inputs: np.ndarray = field(repr=False)
    outputs: np.ndarray = field(repr=False)
    q0: np.ndarray = field(repr=False)
    diverged: np.ndarray = field(repr=False)
    newton_iterations: int = 0
    steps: int = 0
    backend: str = "numba"
    settling_time: float = math.nan
    natural_frequencies: np.ndarray = field(default=None, repr=False)
    profiles: list = field(default_factory=list, repr=False)
    messages: list = field(default_factory=list)

    # ------------------------------------------------------------------ status
    @property
    def batch(self) -> int:
        return int(self.speed.shape[0])

    @property
    def status(self) -> int:
        count = int(np.count_nonzero(self.diverged))
        return COMPLETE if count == 0 else FAILED if count == self.batch else PARTIAL

    @property
    def message(self) -> str:
        count = int(np.count_nonzero(self.diverged))
        if count == 0:
            return "complete" + (f" ({len(self.messages)} note(s): {self.messages[0]})" if self.messages else "")
        return f"{count} of {self.batch} members diverged: " + "; ".join(m for m in self.messages if "diverged" in m)

    # ------------------------------------------------------------------ signals
    @property
    def window(self) -> slice:
        """The stored samples of the statistics window."""
        i0 = int(round(self.settle / self.dt))
        return slice(i0, i0 + int(round(self.duration / self.dt)))

    def signal(self, name):
        """The whole record (S, B) of an output, coordinate, velocity (``<q>_dot``) or input."""
        m = self.model
        if name in m.output_names:
            return self.outputs[m.output_names.index(name)]
        if name in m.coordinates:
            return self.q[m.coordinates.index(name)]
        if name in m.velocities:
            return self.qd[m.velocities.index(name)]
        if name in m.input_names:
            return self.inputs[m.input_names.index(name)]
        known = ", ".join(tuple(m.output_names) + tuple(m.coordinates) + tuple(m.input_names))
        raise InputError(f"unknown signal {name!r}; the model has {known}")

    def record(self, name):
        """The statistics window of :meth:`signal`, (S_w, B)."""
        return self.signal(name)[self.window]

    def _per_member(self, values):
        values = np.asarray(values, dtype=float)
        return float(values[0]) if self.batch == 1 else values

    def mean(self, name):
        """Mean over the window, (B,) or a float for one member."""
        return self._per_member(np.mean(self.record(name), axis=0))

    def rms(self, name):
        """Root mean square over the window (mean included), (B,) or a float."""
        return self._per_member(np.sqrt(np.mean(self.record(name) ** 2, axis=0)))

    def std(self, name):
        """Standard deviation over the window, (B,) or a float."""
        return self._per_member(np.std(self.record(name), axis=0))

    def extremes(self, name):
        """(min, max) over the window, each (B,) or a float."""
        x = self.record(name)
        return self._per_member(np.min(x, axis=0)), self._per_member(np.max(x, axis=0))

    def histogram(self, name, bins=50, member=0):
        """(counts, edges) of the window of member ``member`` (numpy.histogram, density)."""
        return np.histogram(self.record(name)[:, int(member)], bins=bins, density=True)

    def psd(self, name, member=0, nperseg=None):
        """Welch's one-sided PSD over the window: (f (Hz), S (unit^2/Hz)); Hann segments of
        ``nperseg`` samples (default: about 20 s, at most the window)."""
        from scipy.signal import welch

        x = self.record(name)[:, int(member)]
        nper = int(nperseg or min(x.size, 1 << int(round(math.log2(max(20.0 / self.dt, 16))))))
        return welch(x, fs=1.0 / self.dt, window="hann", nperseg=nper, detrend="constant")

    def weighted_rms(self, name, weighting="Wk"):
        """ISO 2631-1 weighted RMS of an acceleration over the window, (B,) or a float."""
        from qvsym.vehicle.iso2631 import weighted_signal

        aw = weighted_signal(self.record(name).T, self.dt, weighting)
        return self._per_member(np.sqrt(np.mean(aw ** 2, axis=-1)))

    def comfort(self, name="body_acc", weighting="Wk", member=None):
        """ISO 2631-1 :class:`~qvsym.vehicle.iso2631.ComfortValues` (a_w, VDV, MTVV, crest
        factor, reaction) of an acceleration over the window: one per member (a list), or of
        ``member``."""
        from qvsym.vehicle.iso2631 import comfort_values

        x = self.record(name)
        if member is not None:
            return comfort_values(x[:, int(member)], self.dt, weighting)
        if np.any(self.diverged):
            raise InputError("some members diverged (their records hold NaN); ask for comfort(member=b) of the "
                             "others")
        values = comfort_values(x.T, self.dt, weighting)
        return values[0] if self.batch == 1 else values

    def road_holding(self, rattle_space=None, tire_load=None, travel=None):
        """:class:`~qvsym.vehicle.road_holding.RoadHolding` of the outputs whose names start with
        ``tire_load_ratio`` and ``travel`` (or the given lists)."""
        from qvsym.vehicle.road_holding import RoadHolding

        names = self.model.output_names
        tire_load = [n for n in names if n.startswith("tire_load_ratio")] if tire_load is None else list(tire_load)
        travel = [n for n in names if n.startswith("travel")] if travel is None else list(travel)
        records = {n: self.record(n) for n in set(tire_load) | set(travel)}
        return RoadHolding.from_records(records, tire_load, travel, rattle_space)

    # ------------------------------------------------------------------ output
    def table(self):
        """Statistics of every output per member: list of dicts (speed, seed, name, mean,
        rms, std, min, max)."""
        rows = []
        for b in range(self.batch):
            for name in self.model.output_names:
                x = self.record(name)[:, b]
                rows.append({"speed": float(self.speed[b]), "seed": int(self.seed[b]), "output": name,
                             "unit": self.model.unit_of(name), "mean": float(np.mean(x)),
                             "rms": float(np.sqrt(np.mean(x ** 2))), "std": float(np.std(x)),
                             "min": float(np.min(x)), "max": float(np.max(x))})
        return rows

    def to_json(self):
        return {"model": self.model.name, "road_class": self.road_class, "speed": self.speed.tolist(),
                "seed": self.seed.tolist(), "dt": self.dt, "settle": self.settle, "duration": self.duration,
                "settling_time": self.settling_time, "backend": self.backend,
                "wheels": [w.to_json() for w in self.wheels], "statistics": self.table(),
                "profiles": self.profiles, "messages": list(self.messages), **status_fields(self)}

    def plot_psd(self, name, spectrum=None, member=0, ax=None):
        """Welch PSD of ``name`` against frequency (Hz), with the exact linear PSD of
        ``spectrum`` (a :class:`~qvsym.vehicle.road_spectral.RoadSpectrum`) dashed. Returns the Axes."""
        from qvsym.plotting.road import plot_road_psd

        return plot_road_psd(self, name, spectrum=spectrum, member=member, ax=ax)

    def plot(self, names=None, member=0, fig=None):
        """Time histories of ``names`` (default the road inputs and the first outputs). Returns the Figure."""
        from qvsym.plotting.road import plot_road_response

        return plot_road_response(self, names=names, member=member, fig=fig)


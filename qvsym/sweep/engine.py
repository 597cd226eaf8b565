"""Chunked, checkpointed sweeps over 1-D and 2-D grids of exciter frequency and parameters.

A sweep is a model, a grid over one or two axes (``omega`` and/or any model parameter), a
quantity computed at every grid point (``"motion"``, ``"lyapunov"`` or ``"amplitude"``,
see :mod:`qvsym.sweep.quantities`) and the time-integration settings. The grid is cut into
chunks of ``chunk_size`` points; each chunk is one batched Newmark run followed by the
quantity, computed by the pure top-level function :func:`compute_chunk` of (spec, chunk
index). That makes every chunk independent of where, when and next to what it runs: the
result is bit-for-bit the same in this process, on a local process pool with any number of
workers, or on a Dask cluster (:mod:`qvsym.sweep.backends`).

With a store folder (:mod:`qvsym.sweep.store`) every finished chunk is saved atomically
with a checksum and recorded in a manifest next to the full specification; running the same
sweep again computes only the missing chunks, and a store of a different sweep is refused.

Example::

    import qvsym
    from qvsym.sweep.engine import Axis, sweep
    model = qvsym.load_model("quarter-vehicle")
    result = sweep(model, Axis("omega", 10.0, 20.0, 200), Axis("me", 2.0, 12.0, 100),
                   quantity="motion", periods=300, store="runs/motion-w-me")
    result.plot("map.png")
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import InputError
from qvsym.model.catalog import load_model
from qvsym.model.core import Model
from qvsym.results import COMPLETE, PARTIAL, StatusMixin

__all__ = ["Axis", "SweepSpec", "SweepResult", "sweep", "run_sweep", "compute_chunk", "QUANTITIES",
           "SPEC_FORMAT"]

SPEC_FORMAT = 1
QUANTITIES = ("motion", "lyapunov", "amplitude", "poincare")
OMEGA_NAMES = ("omega", "w")


@dataclass(frozen=True)
class Axis:
    """One axis of a sweep grid: ``n`` evenly spaced values from ``lo`` to ``hi`` inclusive.

    ``name`` is ``"omega"`` (exciter frequency, rad/s; ``"w"`` is accepted) or a parameter
    name of the model (SI units of that parameter).
    """

    name: str
    lo: float
    hi: float
    n: int

    def __post_init__(self):
        name = "omega" if self.name in OMEGA_NAMES else str(self.name)
        object.__setattr__(self, "name", name)
        lo, hi, n = float(self.lo), float(self.hi), int(self.n)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise InputError(f"axis {name}: bounds must be finite numbers, got {self.lo} and {self.hi}")
        if n < 1:
            raise InputError(f"axis {name}: needs at least 1 point, got {self.n}")
        if n > 1 and hi <= lo:
            raise InputError(f"axis {name}: the upper bound must exceed the lower bound ({lo} .. {hi})")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "n", n)

    @property
    def values(self) -> np.ndarray:
        """The grid values, shape (n,)."""
        return np.linspace(self.lo, self.hi, self.n)

    def to_json(self):
        return {"name": self.name, "lo": self.lo, "hi": self.hi, "n": self.n}


@dataclass(frozen=True)
class SweepSpec:
    """The full specification of a sweep (what the store's manifest records).

    Parameters
    ----------
    model : Model
        The model, with its parameter values (the fixed ones).
    x, y : Axis
        The grid axes; ``y`` is None for a 1-D sweep. Grid point (iy, ix) has flat index
        ``iy * x.n + ix``; chunk k holds flat indices ``k*chunk_size .. (k+1)*chunk_size - 1``.
    quantity : {"motion", "lyapunov", "amplitude", "poincare"}
        What is computed at each point (see :mod:`qvsym.sweep.quantities`).
    omega : float, optional
        Exciter frequency (rad/s) when neither axis is ``omega``.
    periods : int
        Forcing periods integrated per point, transient included.
    transient : int, optional
        Periods discarded before steady-state results (default: half of ``periods``).
    steps_per_period : int
        Newmark steps per forcing period.
    x0, v0 : tuple of float, optional
        Initial displacements (m) and velocities (m/s) of every DOF (default: at rest).
    dof : int
        DOF whose amplitude is reported by ``"amplitude"``.
    max_period : int
        Largest period N that ``"motion"`` recognizes as period-N.
    chunk_size : int
        Grid points per chunk (one batched Newmark run each).
    engine : {"auto", "numba", "numpy"}
        Integration engine of :mod:`qvsym.time.newmark` / :mod:`qvsym.dynamics.lyapunov`. Bit-for-bit
        identity holds between runs that use the same engine (``"auto"``: numba when
        installed).
    qvsym_version : str
        The qvsym version that made the spec (default: this one). A worker with another
        version refuses the chunk rather than mix results of two versions.
    """

    model: Model
    x: Axis
    y: Axis | None = None
    quantity: str = "amplitude"
    omega: float | None = None
    periods: int = 300
    transient: int | None = None
    steps_per_period: int = 128
    x0: tuple | None = None
    v0: tuple | None = None
    dof: int = 0
    max_period: int = 8
    chunk_size: int = 64
    engine: str = "auto"
    qvsym_version: str = field(default_factory=lambda: _version())

    def __post_init__(self):
        model = load_model(self.model) if not isinstance(self.model, Model) else self.model
        object.__setattr__(self, "model", model)
        if self.quantity not in QUANTITIES:
            raise InputError(f"unknown quantity {self.quantity!r}: use one of {', '.join(QUANTITIES)}")
        axes = [self.x] + ([self.y] if self.y is not None else [])
        for ax in axes:
            if not isinstance(ax, Axis):
                raise InputError(f"sweep axes must be Axis objects, got {type(ax).__name__}")
            if ax.name != "omega" and ax.name not in model.parameter_names:
                raise InputError(
                    f"axis {ax.name!r} is neither omega nor a parameter of {model.name} "
                    f"({', '.join(model.parameter_names)})"
                )
        if self.y is not None and self.y.name == self.x.name:
            raise InputError(f"both axes sweep {self.x.name}: give two different quantities")
        names = [ax.name for ax in axes]
        if "omega" in names:
            if self.omega is not None:
                raise InputError("omega is an axis of the sweep: do not also give a fixed omega")
        else:
            if self.omega is None:
                raise InputError("neither axis is omega: give the fixed exciter frequency (--omega W, rad/s)")
            object.__setattr__(self, "omega", _positive(self.omega, "omega"))
        for ax in axes:
            if ax.name == "omega" and ax.lo <= 0:
                raise InputError(f"axis omega: frequencies must be positive, got {ax.lo}")
        periods = _whole(self.periods, "periods", 1)
        transient = periods // 2 if self.transient is None else _whole(self.transient, "transient", 0)
        if transient >= periods:
            raise InputError(f"transient ({transient}) must be smaller than periods ({periods})")
        object.__setattr__(self, "periods", periods)
        object.__setattr__(self, "transient", transient)
        object.__setattr__(self, "steps_per_period", _whole(self.steps_per_period, "steps_per_period", 8))
        object.__setattr__(self, "chunk_size", _whole(self.chunk_size, "chunk_size", 1))
        object.__setattr__(self, "max_period", _whole(self.max_period, "max_period", 1))
        if not 0 <= int(self.dof) < model.n_dof:
            raise InputError(f"dof {self.dof} out of range: {model.name} has {model.n_dof} DOF (0..{model.n_dof - 1})")
        object.__setattr__(self, "dof", int(self.dof))
        if self.quantity == "motion" and (periods - transient < 100 or self.steps_per_period % 32):
            raise InputError(
                f"motion maps classify over periods - transient = {periods - transient} periods at "
                f"{self.steps_per_period} steps per period: use at least 100 periods after the transient "
                "and a multiple of 32 steps per period"
            )
        if self.engine not in ("auto", "numba", "numpy"):
            raise InputError(f"unknown engine {self.engine!r}: use 'auto', 'numba' or 'numpy'")
        for what in ("x0", "v0"):
            v = getattr(self, what)
            if v is not None:
                v = tuple(float(a) for a in np.atleast_1d(np.asarray(v, dtype=float)))
                if len(v) != model.n_dof or not all(map(math.isfinite, v)):
                    raise InputError(f"{what} needs {model.n_dof} finite values (one per DOF), got {v}")
                object.__setattr__(self, what, v)

    # ------------------------------------------------------------------ grid
    @property
    def axes(self):
        return (self.x,) if self.y is None else (self.x, self.y)

    @property
    def shape(self):
        """Shape of the result arrays: (x.n,) or (y.n, x.n)."""
        return (self.x.n,) if self.y is None else (self.y.n, self.x.n)

    @property
    def n_points(self) -> int:
        return int(np.prod(self.shape))

    @property
    def n_chunks(self) -> int:
        return -(-self.n_points // self.chunk_size)

    def chunk_points(self, index) -> np.ndarray:
        """Flat grid indices of chunk ``index``, shape (B,)."""
        index = int(index)
        if not 0 <= index < self.n_chunks:
            raise InputError(f"chunk {index} out of range 0..{self.n_chunks - 1}")
        return np.arange(index * self.chunk_size, min((index + 1) * self.chunk_size, self.n_points))

    def point_values(self, points):
        """Exciter frequency (B,) rad/s and parameters (P, B) at flat grid indices ``points``."""
        points = np.asarray(points, dtype=np.int64)
        ix = points % self.x.n
        coords = {self.x.name: self.x.values[ix]}
        if self.y is not None:
            coords[self.y.name] = self.y.values[points // self.x.n]
        B = points.size
        omega = coords.get("omega", np.full(B, self.omega if self.omega is not None else np.nan))
        params = np.array([np.broadcast_to(coords.get(name, value), (B,)) for name, value in self.model.parameters],
                          dtype=float).reshape(len(self.model.parameters), B)
        return np.asarray(omega, dtype=float), params

    # ------------------------------------------------------------------ record
    def to_json(self) -> dict:
        """The specification as JSON data; equal specs give equal JSON (the store's key)."""
        from qvsym.sweep.quantities import quantity_fields, quantity_method

        return {
            "format": SPEC_FORMAT,
            "qvsym_version": self.qvsym_version,
            "model": {"name": self.model.name, "fingerprint": self.model.fingerprint,
                      "parameters": {k: v for k, v in self.model.parameters},
                      "coordinates": list(self.model.coordinates)},
            "x": self.x.to_json(),
            "y": None if self.y is None else self.y.to_json(),
            "quantity": self.quantity,
            "method": quantity_method(self.quantity),
            "fields": quantity_fields(self.quantity),
            "settings": {"omega": self.omega, "periods": self.periods, "transient": self.transient,
                         "steps_per_period": self.steps_per_period,
                         "x0": None if self.x0 is None else list(self.x0),
                         "v0": None if self.v0 is None else list(self.v0),
                         "dof": self.dof, "max_period": self.max_period, "engine": self.engine},
            "chunk_size": self.chunk_size,
        }


def _version():
    from qvsym import __version__

    return __version__


def _whole(value, what, least):
    try:
        v = int(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a whole number, got {value!r}") from None
    if v != value or v < least:
        raise InputError(f"{what} must be a whole number >= {least}, got {value!r}")
    return v


def _positive(value, what):
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{what} must be a positive number, got {value!r}")
    return v


def compute_chunk(spec: SweepSpec, index: int) -> dict:
    """Compute chunk ``index`` of ``spec``: a dict of arrays of shape (B,), one per field.

    Pure (no I/O, no randomness, no global state): the result depends on ``spec`` and
    ``index`` only, whatever process or machine runs it.
    """
    from qvsym.sweep.quantities import compute_quantity

    here = _version()
    if spec.qvsym_version != here:
        raise InputError(f"this worker runs qvsym {here} but the sweep was made by qvsym {spec.qvsym_version}: "
                         "install the same version on every Dask worker")
    omega, params = spec.point_values(spec.chunk_points(index))
    return compute_quantity(spec, omega, params)


@dataclass(frozen=True)
class SweepResult(StatusMixin):
    """A finished sweep.

    Attributes
    ----------
    spec : SweepSpec
    fields : dict of str -> ndarray
        Result arrays of shape ``spec.shape`` (y along the first axis of a 2-D map), followed
        by per-point dimensions for ``"poincare"`` (2n, K): see
        :func:`qvsym.sweep.quantities.quantity_fields` for the names and units per quantity.
    computed : tuple of int
        Chunks computed in this run.
    reused : tuple of int
        Chunks read from the store (finished by an earlier run).
    store : str or None
        The store folder.
    messages : tuple of str
        Notes of the run (chunks of the store that were invalid and recomputed).
    status, message, success :
        As in :mod:`qvsym.results`: PARTIAL when some points diverged (a "diverged" field).
    """

    spec: SweepSpec
    fields: dict
    computed: tuple = ()
    reused: tuple = ()
    store: str | None = None
    messages: tuple = field(default=())

    @property
    def status(self) -> int:
        diverged = self.fields.get("diverged")
        return PARTIAL if diverged is not None and np.any(diverged) else COMPLETE

    @property
    def message(self) -> str:
        diverged = self.fields.get("diverged")
        if self.status == PARTIAL:
            return f"{int(np.count_nonzero(diverged))} of {self.spec.n_points} points diverged"
        return "complete"

    @property
    def values(self) -> np.ndarray:
        """The main field of the quantity (motion codes, exponents (1/s) or amplitudes)."""
        from qvsym.sweep.quantities import MAIN_FIELD

        return self.fields[MAIN_FIELD[self.spec.quantity]]

    def to_json(self) -> dict:
        from qvsym.sweep.quantities import result_json

        return result_json(self)

    def to_xarray(self):
        """The map as an ``xarray.Dataset``: the axes as coordinates with units, every field a
        variable (:mod:`qvsym.sweep.map_labelled`). Needs ``qvsym[xarray]``."""
        from qvsym.sweep.map_labelled import map_dataset

        return map_dataset(self)

    def save(self, path):
        """Write :meth:`to_xarray` to ``path`` (``.nc`` netCDF or ``.zarr``); :meth:`load` reads it back."""
        from qvsym.labelled import save_dataset

        return save_dataset(self.to_xarray(), path)

    @classmethod
    def load(cls, path):
        """The SweepResult of a ``.nc`` or ``.zarr`` written by :meth:`save` (or ``qvsym map --out``)."""
        from qvsym.labelled import load_dataset
        from qvsym.sweep.map_labelled import map_parts

        model, js, fields = map_parts(load_dataset(path), source=str(path))
        s = dict(js["settings"])
        spec = SweepSpec(model=model, x=Axis(**js["x"]), y=None if js["y"] is None else Axis(**js["y"]),
                         quantity=js["quantity"], omega=s["omega"], periods=s["periods"], transient=s["transient"],
                         steps_per_period=s["steps_per_period"], x0=s["x0"], v0=s["v0"], dof=s["dof"],
                         max_period=s["max_period"], chunk_size=js["chunk_size"], engine=s["engine"],
                         qvsym_version=js["qvsym_version"])
        return cls(spec=spec, fields=fields, messages=(f"read from {path}",))

    def plot(self, path=None, ax=None):
        """Draw the map (or the 1-D curve) on ``ax`` or a new figure; save to ``path`` if given.
        Returns the matplotlib Axes."""
        from qvsym.plotting.maps import plot_map

        return plot_map(self, path=path, ax=ax)


def run_sweep(spec: SweepSpec, store=None, backend=None, workers=None, scheduler=None, progress=False,
              executor=None, store_format=None):
    """Run (or resume) the sweep ``spec``; return a :class:`SweepResult`.

    Parameters
    ----------
    spec : SweepSpec
    store : str or Path, optional
        Folder for durable results. Chunks already finished there (verified by checksum)
        are reused; invalid ones are recomputed; a different sweep's store is refused.
    backend : {"serial", "processes", "dask"}, optional
        Default: ``"dask"`` if ``scheduler`` is given, else ``"processes"``.
    workers : int, optional
        Local worker processes (default: all cores; 1 runs in this process).
    scheduler : str or distributed.Client, optional
        Address of a Dask scheduler, for example ``"tcp://10.0.0.5:8786"``.
    progress : bool
        Show chunks done / total with rate and time left (tqdm, on stderr).
    executor : concurrent.futures.Executor, optional
        A running process pool to use (backend ``"processes"``), kept warm across sweeps.
    store_format : {None, "zarr", "npz"}
        Format of a new store (:func:`qvsym.sweep.store.open_store`): default Zarr when zarr is
        installed, else npz (said in the result's messages). An existing store keeps its own.
    """
    from qvsym.sweep.backends import run_chunks
    from qvsym.sweep.quantities import quantity_fields
    from qvsym.sweep.map_labelled import store_fields, store_layout
    from qvsym.sweep.store import open_store

    if backend is None:
        backend = "dask" if scheduler is not None else "processes"
    fields = quantity_fields(spec.quantity)
    n = spec.n_chunks
    chunks, messages = {}, []
    db = None
    if store is not None:
        db = open_store(store, spec.to_json(), n, store_fields(spec), store_layout(spec), store_format=store_format)
        for i in sorted(db.done):
            arrays = db.load(i)
            if arrays is not None:
                chunks[i] = arrays
        messages += list(db.notes)
        messages += [f"chunk {i} in the store was invalid ({why}); recomputed" for i, why in db.rejected]
    reused = tuple(sorted(chunks))
    missing = [i for i in range(n) if i not in chunks]
    bar = _progress(progress, n, len(chunks))
    try:
        for i, arrays in run_chunks(compute_chunk, spec, missing, backend=backend, workers=workers,
                                    scheduler=scheduler, executor=executor):
            arrays = {k: np.asarray(arrays[k], dtype=fields[k]["dtype"]) for k in fields}
            if db is not None:
                db.write(i, arrays)
            chunks[i] = arrays
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        if db is not None:
            db.write_manifest(force=True)
    out = {}
    for name, info in fields.items():
        flat = np.concatenate([chunks[i][name] for i in range(n)])
        out[name] = flat.reshape(spec.shape + flat.shape[1:])
    return SweepResult(spec=spec, fields=out, computed=tuple(missing), reused=reused,
                       store=None if store is None else str(store), messages=tuple(messages))


def sweep(model, x, y=None, quantity="amplitude", *, store=None, backend=None, workers=None, scheduler=None,
          progress=False, **settings):
    """Build a :class:`SweepSpec` from ``model``, axes and settings, and run it.

    ``x`` and ``y`` are :class:`Axis` objects or ``(name, lo, hi, n)`` tuples; ``settings``
    are the other fields of :class:`SweepSpec` (omega, periods, transient, steps_per_period,
    x0, v0, dof, max_period, chunk_size). See :func:`run_sweep` for the rest.
    """
    x = x if isinstance(x, Axis) else Axis(*x)
    y = y if y is None or isinstance(y, Axis) else Axis(*y)
    spec = SweepSpec(model=load_model(model), x=x, y=y, quantity=quantity, **settings)
    return run_sweep(spec, store=store, backend=backend, workers=workers, scheduler=scheduler, progress=progress)


def _progress(enabled, total, initial):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="chunk", desc="sweep", dynamic_ncols=True, smoothing=0.1)

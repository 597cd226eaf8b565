"""The speed x road class study: comfort and road holding of a car over a grid of speeds,
ISO 8608 classes and road seeds, on the sweep engine's machinery.

A :class:`RoadGridSpec` is the full specification (model with its parameter values, speeds,
classes, seeds, duration, what is measured). Grid point (speed i, class j, seed k) has the flat
index (i n_class + j) n_seed + k; chunk c is the point (speed, class) c with all its seeds, one
batched :func:`~qvsym.vehicle.road_response.road_response` each, computed by the pure function
:func:`compute_road_chunk` of (spec, c). So a chunk's result depends on the spec and its index
only: it is the same in this process, in a local process pool or on a Dask cluster
(:func:`qvsym.sweep.backends.run_chunks`), and with a store folder
(:func:`qvsym.sweep.store.open_store`) every finished chunk is saved with a checksum and a run
of the same study resumes where it stopped; a store of a different study is refused.

Fields per grid point (arrays (n_speed, n_class, n_seed)): ``aw`` (ISO 2631-1 weighted RMS of
``acceleration``, m/s^2), ``vdv``, ``mtvv``, ``crest_factor``, ``rms_<output>`` for every output,
``lift_off_<tire load output>`` (fraction of the time off the road), ``rattle_<travel output>``
(fraction of the time beyond ``rattle_space``, when given), ``diverged``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import InputError
from qvsym.model.catalog import load_model
from qvsym.model.core import Model
from qvsym.results import COMPLETE, PARTIAL, StatusMixin, status_fields
from qvsym.road.iso8608 import CLASSES
from qvsym.vehicle.road_fields import grid_fields

__all__ = ["RoadGridSpec", "RoadGrid", "road_grid", "compute_road_chunk", "grid_fields"]

SPEC_FORMAT = 1


def _version():
    from qvsym import __version__

    return __version__


@dataclass(frozen=True)
class RoadGridSpec:
    """The specification of a speed x class x seed study (what a store's manifest records).

    Parameters
    ----------
    model : Model
    speeds : tuple of float
        Speeds (m/s).
    classes : str or tuple of str
        ISO 8608 classes, e.g. "ABCDEFGH".
    seeds : tuple of int
        Road seeds (one random road per seed and speed; the same phases for every class).
    duration : float
        Statistics window per run (s).
    acceleration : str
        Output weighted for comfort.
    weighting : str
        ISO 2631-1 weighting of ``acceleration``.
    rattle_space : float, optional
        Suspension rattle space (m) for the bump-stop probability.
    dt : float, optional
        Time step (s); default the road response's (per chunk, from its speed).
    qvsym_version : str
    """

    model: Model
    speeds: tuple
    classes: tuple = tuple(CLASSES)
    seeds: tuple = (0, 1, 2)
    duration: float = 100.0
    acceleration: str = "body_acc"
    weighting: str = "Wk"
    rattle_space: float | None = None
    dt: float | None = None
    qvsym_version: str = field(default_factory=_version)

    def __post_init__(self):
        model = self.model if isinstance(self.model, Model) else load_model(self.model)
        object.__setattr__(self, "model", model)
        speeds = tuple(float(v) for v in np.atleast_1d(np.asarray(self.speeds, dtype=float)))
        if not speeds or not all(math.isfinite(v) and v > 0 for v in speeds):
            raise InputError(f"speeds must be positive numbers (m/s), got {self.speeds!r}")
        classes = tuple(c.strip().upper() for c in self.classes)
        bad = [c for c in classes if len(c) != 1 or c not in CLASSES]
        if not classes or bad:
            raise InputError(f"unknown road class {bad[0] if bad else ''!r}; ISO 8608 classes are {', '.join(CLASSES)}")
        seeds = tuple(int(s) for s in self.seeds)
        if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
            raise InputError(f"seeds must be distinct whole numbers >= 0, got {self.seeds!r}")
        duration = float(self.duration)
        if not (math.isfinite(duration) and duration > 0):
            raise InputError(f"duration must be positive (s), got {self.duration!r}")
        if self.acceleration not in model.output_names:
            raise InputError(f"the model {model.name!r} has no output {self.acceleration!r} to weight; give "
                             f"acceleration=NAME (outputs: {', '.join(model.output_names) or 'none'})")
        if self.rattle_space is not None and not float(self.rattle_space) > 0:
            raise InputError(f"rattle_space must be a positive distance (m), got {self.rattle_space!r}")
        for name, value in (("speeds", speeds), ("classes", classes), ("seeds", seeds), ("duration", duration)):
            object.__setattr__(self, name, value)

    @property
    def shape(self):
        return (len(self.speeds), len(self.classes), len(self.seeds))

    @property
    def n_points(self) -> int:
        return int(np.prod(self.shape))

    @property
    def n_chunks(self) -> int:
        return len(self.speeds) * len(self.classes)

    def chunk(self, index):
        """(speed, class) of chunk ``index``."""
        index = int(index)
        if not 0 <= index < self.n_chunks:
            raise InputError(f"chunk {index} out of range 0..{self.n_chunks - 1}")
        return self.speeds[index // len(self.classes)], self.classes[index % len(self.classes)]

    def to_json(self) -> dict:
        return {"format": SPEC_FORMAT, "kind": "road-grid", "qvsym_version": self.qvsym_version,
                "model": {"name": self.model.name, "fingerprint": self.model.fingerprint,
                          "parameters": dict(self.model.parameters)},
                "speeds": list(self.speeds), "classes": list(self.classes), "seeds": list(self.seeds),
                "duration": self.duration, "acceleration": self.acceleration, "weighting": self.weighting,
                "rattle_space": self.rattle_space, "dt": self.dt, "fields": grid_fields(self)}


def compute_road_chunk(spec: RoadGridSpec, index: int) -> dict:
    """The fields (arrays (n_seed,)) of chunk ``index`` of ``spec``: pure, no I/O."""
    from qvsym.vehicle.iso2631 import comfort_values
    from qvsym.vehicle.road_response import road_response

    if spec.qvsym_version != _version():
        raise InputError(f"this worker runs qvsym {_version()} but the study was made by qvsym "
                         f"{spec.qvsym_version}: install the same version everywhere")
    speed, road_class = spec.chunk(index)
    res = road_response(spec.model, road_class, speed=speed, duration=spec.duration, seed=list(spec.seeds),
                        dt=spec.dt)
    fields = grid_fields(spec)
    out = {k: np.full(len(spec.seeds), np.nan) for k in fields}
    out["diverged"] = np.asarray(res.diverged, dtype=bool)
    holding = res.road_holding(rattle_space=spec.rattle_space)
    ok = np.flatnonzero(~res.diverged)
    values = comfort_values(res.record(spec.acceleration)[:, ok].T, res.dt, spec.weighting) if ok.size else []
    for b, c in zip(ok, values):
        out["aw"][b], out["vdv"][b], out["mtvv"][b], out["crest_factor"][b] = c.aw, c.vdv, c.mtvv, c.crest_factor
        for n in spec.model.output_names:
            out[f"rms_{n}"][b] = float(np.sqrt(np.mean(res.record(n)[:, b] ** 2)))
        for n, v in holding.lift_off.items():
            out[f"lift_off_{n}"][b] = v[b]
        for n, v in holding.rattle.items():
            out[f"rattle_{n}"][b] = v[b]
    return {k: np.asarray(v, dtype=fields[k]) for k, v in out.items()}


@dataclass(frozen=True)
class RoadGrid(StatusMixin):
    """A finished study: ``fields`` name -> array (n_speed, n_class, n_seed) (module docstring)."""

    spec: RoadGridSpec
    fields: dict
    computed: tuple = ()
    reused: tuple = ()
    store: str | None = None
    messages: tuple = ()

    @property
    def status(self) -> int:
        return PARTIAL if np.any(self.fields["diverged"]) else COMPLETE

    @property
    def message(self) -> str:
        count = int(np.count_nonzero(self.fields["diverged"]))
        return f"{count} of {self.spec.n_points} runs diverged" if count else "complete"

    def seed_mean(self, name):
        """Mean over the seeds (diverged runs left out), (n_speed, n_class)."""
        x = np.where(self.fields["diverged"], np.nan, self.fields[name])
        with np.errstate(invalid="ignore"):
            return np.nanmean(x, axis=-1) if np.any(np.isfinite(x)) else np.full(self.spec.shape[:2], np.nan)

    def to_json(self):
        return {"spec": self.spec.to_json(), "fields": {k: v.tolist() for k, v in self.fields.items()},
                "computed": list(self.computed), "reused": list(self.reused), "store": self.store,
                "messages": list(self.messages), **status_fields(self)}

    def to_xarray(self):
        """The study as an ``xarray.Dataset`` (dimensions speed, road_class, seed; units as
        attributes; see :mod:`qvsym.vehicle.road_fields`). Needs ``qvsym[xarray]``."""
        from qvsym.vehicle.road_fields import road_grid_dataset

        return road_grid_dataset(self)

    def save(self, path):
        """Write :meth:`to_xarray` to ``path``: ``.nc`` netCDF or ``.zarr`` Zarr. Returns the path."""
        from qvsym.labelled import save_dataset

        return save_dataset(self.to_xarray(), path)

    def plot(self, name="aw", fig=None):
        """The seed mean of ``name`` against speed, one line per class. Returns the Figure."""
        from qvsym.plotting.road import plot_road_grid

        return plot_road_grid(self, name=name, fig=fig)


def road_grid(model, speeds, classes=CLASSES, seeds=(0, 1, 2), *, duration=100.0, acceleration="body_acc",
              weighting="Wk", rattle_space=None, dt=None, store=None, backend=None, workers=None, scheduler=None,
              progress=False, executor=None, store_format=None) -> RoadGrid:
    """Run (or resume) a speed x class x seed study; ``backend``, ``workers``, ``scheduler``,
    ``executor``, ``store`` and ``store_format`` as for :func:`qvsym.sweep.engine.run_sweep`."""
    from qvsym.sweep.backends import run_chunks
    from qvsym.sweep.store import open_store
    from qvsym.vehicle.road_fields import road_store_fields, road_store_layout

    spec = RoadGridSpec(model=model, speeds=speeds, classes=tuple(classes), seeds=tuple(seeds), duration=duration,
                        acceleration=acceleration, weighting=weighting, rattle_space=rattle_space, dt=dt)
    fields = grid_fields(spec)
    backend = backend or ("dask" if scheduler is not None else "processes")
    chunks, messages, db = {}, [], None
    if store is not None:
        db = open_store(store, spec.to_json(), spec.n_chunks, road_store_fields(spec), road_store_layout(spec),
                        store_format=store_format)
        for i in sorted(db.done):
            arrays = db.load(i)
            if arrays is not None:
                chunks[i] = arrays
        messages += list(db.notes)
        messages += [f"chunk {i} in the store was invalid ({why}); recomputed" for i, why in db.rejected]
    reused = tuple(sorted(chunks))
    missing = [i for i in range(spec.n_chunks) if i not in chunks]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=spec.n_chunks, initial=len(chunks), unit="run", desc="road grid", dynamic_ncols=True)
    try:
        for i, arrays in run_chunks(compute_road_chunk, spec, missing, backend=backend, workers=workers,
                                    scheduler=scheduler, executor=executor):
            arrays = {k: np.asarray(arrays[k], dtype=fields[k]) for k in fields}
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
    out = {name: np.stack([chunks[i][name] for i in range(spec.n_chunks)]).reshape(spec.shape) for name in fields}
    return RoadGrid(spec=spec, fields=out, computed=tuple(missing), reused=reused,
                    store=None if store is None else str(store), messages=tuple(messages))

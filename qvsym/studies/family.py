"""Parameter studies: families of amplitude-frequency curves (or bifurcation diagrams) for
several values of one model parameter, drawn in one figure (the paper's study of the
influence of damping, exciter amplitude and exciter frequency)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.model.catalog import load_model
from qvsym.results import COMPLETE, FAILED, PARTIAL, STOPPED, StatusMixin, status_fields

__all__ = ["Study", "frc_family", "bifurcation_family"]


@dataclass(frozen=True, eq=False)
class Study(StatusMixin):
    """A family of results, one per value of ``parameter``.

    Attributes
    ----------
    model : Model
        The base model.
    parameter : str
        The varied model parameter.
    values : tuple of float
        Its values (units of the parameter).
    kind : str
        ``"frc"`` (items are Curves) or ``"bifurcation"`` (items are bifurcation diagrams).
    items : list
    messages : list of str
        Members that failed or stopped at a limit (partial results are kept and drawn).
    """

    model: object
    parameter: str
    values: tuple
    kind: str
    items: list = field(repr=False)
    messages: list = field(default_factory=list)

    @property
    def status(self) -> int:
        """PARTIAL when some members failed, STOPPED when some stopped at a limit (as
        ``max_points``) and none failed, else COMPLETE (``messages`` names them)."""
        codes = [int(getattr(it, "status", COMPLETE)) for it in self.items]
        if any(c == FAILED or c == PARTIAL for c in codes):
            return PARTIAL
        if any(c == STOPPED for c in codes):
            return STOPPED
        return PARTIAL if self.messages else COMPLETE

    @property
    def message(self) -> str:
        return "; ".join(self.messages) if self.messages else "complete"

    def to_json(self, dof=None):
        return {"parameter": self.parameter, "values": list(self.values), "kind": self.kind,
                "model": self.model.name, "params": self.model.params, "messages": self.messages,
                **status_fields(self),
                "members": [it.to_json(dof) if self.kind == "frc" else it.to_json() for it in self.items]}

    def to_xarray(self):
        """The family as one ``xarray.Dataset`` along the varied parameter
        (:mod:`qvsym.studies.family_labelled`); needs ``qvsym[xarray]``."""
        from qvsym.studies.family_labelled import family_dataset

        return family_dataset(self)

    def save(self, path):
        """Write :meth:`to_xarray` to ``path``: ``.nc`` netCDF or ``.zarr`` Zarr. Returns the path."""
        from qvsym.labelled import save_dataset

        return save_dataset(self.to_xarray(), path)

    def plot(self, ax=None, dof=None):
        """The curves on one Axes (stable solid, unstable dashed, bifurcations marked, one
        colour per value), returned; or stacked bifurcation diagrams, one panel per value, and
        their Figure returned (``ax``: a sequence of Axes, one per member)."""
        from qvsym.plotting.studies import plot_family

        return plot_family(self, ax=ax, dof=dof)


def _values(model, parameter, values):
    model = load_model(model)
    if parameter not in model.parameter_names:
        raise InputError(f"unknown parameter {parameter!r}; the parameters of {model.name} are "
                         f"{', '.join(model.parameter_names)}")
    values = tuple(float(v) for v in values)
    if not values:
        raise InputError(f"give at least one value of {parameter}")
    return model, values


def frc_family(model, parameter=None, values=None, omega=(0.5, 25.0), harmonics=7, progress=None, *, vary=None,
               **kw) -> Study:
    """Amplitude-frequency curves of ``model`` for each value of one parameter, traced together.

    Call as ``frc_family(model, vary={"c1": [150, 250, 400]}, omega=(0.5, 25))`` (or with the
    older ``frc_family(model, "c1", [150, 250, 400], ...)``). All members run on one generated
    module through :func:`qvsym.hb.frc.frc_many`: each keeps its own step control
    and gets exactly the curve :func:`qvsym.frc` gives for it alone, at a fraction of the
    cost of one call per member.

    Parameters
    ----------
    model : Model or str
    vary : dict, optional
        {parameter name: values}, one parameter.
    parameter, values : optional
        The same as two arguments (the older form).
    omega, harmonics
        As :func:`qvsym.frc`.
    progress : callable, optional
        progress(done, total) as members are finished.
    **kw
        Further keyword arguments of :func:`qvsym.frc` (dof, max_points, stability, engine, ...).

    A member whose continuation stops early is kept with its computed part, and named in
    ``Study.messages``.
    """
    from qvsym.hb.frc import frc_many

    parameter, values = _vary(parameter, values, vary)
    model, values = _values(model, parameter, values)
    members = [model.with_params(**{parameter: v}) for v in values]
    results = frc_many(members, omega=omega, harmonics=harmonics, **kw)
    items, messages = [], []
    for k, (v, r) in enumerate(zip(values, results)):
        if isinstance(r, ConvergenceError):
            items.append(r.partial)
            messages.append(f"{parameter} = {v:g}: {r}")
        else:
            items.append(r)
            if r.status != COMPLETE:   # stopped at max_points: say so, the family is not complete
                messages.append(f"{parameter} = {v:g}: {r.message}")
        if progress:
            progress(k + 1, len(values))
    return Study(model, parameter, values, "frc", items, messages)


def _vary(parameter, values, vary):
    if vary is None:
        if parameter is None or values is None:
            raise InputError("give the family as vary={name: values} (or parameter and values)")
        return parameter, values
    if parameter is not None or values is not None:
        raise InputError("give either vary={name: values} or parameter and values, not both")
    if not isinstance(vary, dict) or len(vary) != 1:
        raise InputError(f"vary must name one parameter and its values, as vary={{'c1': [200, 400]}}; got {vary!r}")
    (parameter, values), = vary.items()
    return parameter, values


def bifurcation_family(model, parameter, values, sweep="omega", sweep_values=None, progress=None, store=None,
                       scheduler=None, workers=None, **kw) -> Study:
    """Bifurcation diagrams in ``sweep`` (default the exciter frequency "omega") for each value
    of ``parameter``.

    With ``store``, ``scheduler`` or ``workers`` every member is a fresh-start diagram on the
    chunked sweep engine (:func:`qvsym.sweep.diagram.sweep_diagram`; ``sweep_values`` must then
    be evenly spaced), checkpointed in ``store/<parameter>=<value>`` so an interrupted study
    resumes; otherwise each member is a carried sweep (:func:`qvsym.dynamics.diagram.bifurcation_diagram`).
    """
    from pathlib import Path

    from qvsym.dynamics.diagram import bifurcation_diagram
    from qvsym.sweep.diagram import sweep_diagram

    model, values = _values(model, parameter, values)
    if sweep_values is None:
        sweep_values = np.linspace(0.5, 25.0, 200)
    sweep_values = np.asarray(sweep_values, dtype=float)
    engine = store is not None or scheduler is not None or workers is not None
    if engine and len(sweep_values) > 1 and not np.allclose(np.diff(sweep_values), sweep_values[1] - sweep_values[0]):
        raise InputError("the sweep engine needs evenly spaced sweep values")
    items = []
    for k, v in enumerate(values):
        member = model.with_params(**{parameter: v})
        if engine:
            opts = {key: kw[key] for key in ("omega", "x0", "v0", "transient", "samples", "steps_per_period")
                    if key in kw}
            items.append(sweep_diagram(member, sweep, sweep_values[0], sweep_values[-1], len(sweep_values),
                                       store=None if store is None else Path(store) / f"{parameter}={v:g}",
                                       scheduler=scheduler, workers=workers, **opts))
        else:
            items.append(bifurcation_diagram(member, sweep, sweep_values, **kw))
        if progress:
            progress(k + 1, len(values))
    return Study(model, parameter, values, "bifurcation", items, [])

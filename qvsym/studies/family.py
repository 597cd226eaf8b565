"""Parameter studies: families of amplitude-frequency curves (or bifurcation diagrams) for
several values of one model parameter, drawn in one figure (the paper's study of the
influence of damping, exciter amplitude and exciter frequency)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.model.catalog import load_model

__all__ = ["Study", "frc_family", "bifurcation_family"]


@dataclass(frozen=True, eq=False)
class Study:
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
        Members that stopped early (partial results are kept and drawn).
    """

    model: object
    parameter: str
    values: tuple
    kind: str
    items: list = field(repr=False)
    messages: list = field(default_factory=list)

    def to_json(self, dof=None):
        return {"parameter": self.parameter, "values": list(self.values), "kind": self.kind,
                "model": self.model.name, "params": self.model.params, "messages": self.messages,
                "members": [it.to_json(dof) if self.kind == "frc" else it.to_json() for it in self.items]}

    def plot(self, ax=None, dof=None):
        """One figure: the curves (stable solid, unstable dashed, bifurcations marked), one
        colour per value; or stacked bifurcation diagrams."""
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        unit = dict(self.model.units).get(self.parameter, "")
        if self.kind == "frc":
            if ax is None:
                _, ax = plt.subplots(figsize=(7.5, 4.8))
            for k, (v, c) in enumerate(zip(self.values, self.items)):
                c.plot(ax=ax, dof=dof, color=f"C{k % 10}")
                ax.lines[-1].set_label(None)
            handles = [matplotlib.lines.Line2D([], [], color=f"C{k % 10}", label=f"{self.parameter} = {v:g} {unit}")
                       for k, v in enumerate(self.values)]
            handles += [matplotlib.lines.Line2D([], [], color="k", ls="-", label="stable"),
                        matplotlib.lines.Line2D([], [], color="k", ls="--", label="unstable"),
                        matplotlib.lines.Line2D([], [], color="k", marker="o", mfc="none", ls="", label="fold (jump)")]
            ax.legend(handles=handles, fontsize="small", loc="upper left")
            ax.set_title(f"{self.model.name}: influence of {self.parameter}")
            return ax
        fig, axes = plt.subplots(len(self.items), 1, figsize=(7.5, 2.4 * len(self.items)), sharex=True,
                                 squeeze=False)
        for a, v, d in zip(axes[:, 0], self.values, self.items):
            d.plot(ax=a)
            a.set_title(f"{self.parameter} = {v:g} {unit}", fontsize="small")
        fig.suptitle(f"{self.model.name}: bifurcation diagrams for several {self.parameter}")
        fig.tight_layout()
        return axes[0, 0]


def _values(model, parameter, values):
    model = load_model(model)
    if parameter not in model.parameter_names:
        raise InputError(f"unknown parameter {parameter!r}; the parameters of {model.name} are "
                         f"{', '.join(model.parameter_names)}")
    values = tuple(float(v) for v in values)
    if not values:
        raise InputError(f"give at least one value of {parameter}")
    return model, values


def frc_family(model, parameter, values, omega=(0.5, 25.0), harmonics=7, progress=None, **kw) -> Study:
    """Amplitude-frequency curves of ``model`` for each value of ``parameter``.

    ``progress``: optional callable(done, total). A member whose continuation stops early is
    kept with its computed part, and named in ``Study.messages``.
    """
    from qvsym.hb.continuation import frc

    model, values = _values(model, parameter, values)
    items, messages = [], []
    for k, v in enumerate(values):
        try:
            items.append(frc(model.with_params(**{parameter: v}), omega=omega, harmonics=harmonics, **kw))
        except ConvergenceError as exc:
            if exc.partial is None:
                raise
            items.append(exc.partial)
            messages.append(f"{parameter} = {v:g}: {exc}")
        if progress:
            progress(k + 1, len(values))
    return Study(model, parameter, values, "frc", items, messages)


def bifurcation_family(model, parameter, values, sweep="omega", sweep_values=None, progress=None, store=None,
                       scheduler=None, workers=None, **kw) -> Study:
    """Bifurcation diagrams in ``sweep`` (default the exciter frequency "omega") for each value
    of ``parameter``.

    With ``store``, ``scheduler`` or ``workers`` every member is a fresh-start diagram on the
    chunked sweep engine (:func:`qvsym.bifurcation.sweep_diagram`; ``sweep_values`` must then
    be evenly spaced), checkpointed in ``store/<parameter>=<value>`` so an interrupted study
    resumes; otherwise each member is a carried sweep (:func:`qvsym.bifurcation.bifurcation_diagram`).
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

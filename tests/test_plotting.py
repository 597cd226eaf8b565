"""Figures: drawn on the current backend (images in a notebook kernel), on a given Axes,
one-panel plots return the Axes and multi-panel plots the Figure, readable ticks."""

import os
import subprocess
import sys

import numpy as np
import pytest


def _kernel_outputs(cells, tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.delenv("MPLBACKEND", raising=False)      # the kernel picks its own (inline) backend
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in cells])
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    return [c.outputs for c in nb.cells]


def _images(outputs):
    return [o for o in outputs if o.get("output_type") in ("display_data", "execute_result")
            and "image/png" in o.get("data", {})]


def test_a_plot_in_a_notebook_kernel_shows_and_plain_pyplot_still_shows(tmp_path, monkeypatch):
    outs = _kernel_outputs([
        "import qvsym\nc = qvsym.frc('duffing', omega=(0.5, 2.5), harmonics=1)\nax = c.plot()",
        "import matplotlib.pyplot as plt\nplt.plot([0, 1], [1, 0]);",
        "import matplotlib\nprint(matplotlib.get_backend())",
    ], tmp_path, monkeypatch)
    assert len(_images(outs[0])) == 1, outs[0]        # the qvsym figure, once
    assert len(_images(outs[1])) == 1, outs[1]        # and a plain pyplot figure after it
    assert "inline" in outs[2][0]["text"]              # qvsym did not switch the backend


def test_plot_methods_keep_the_backend_they_find(tmp_path):
    code = ("import matplotlib, qvsym\n"
            "before = matplotlib.get_backend()\n"
            "qvsym.frc('duffing', omega=(0.5, 2.5), harmonics=1).plot()\n"
            "qvsym.simulate('duffing', 1.0, periods=5, steps_per_period=32, backend='numpy').plot()\n"
            "print(before, matplotlib.get_backend())\n")
    env = dict(os.environ, MPLBACKEND="svg")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["svg", "svg"]


def test_one_panel_plots_return_the_axes_they_drew_on_and_multi_panel_the_figure():
    import matplotlib.pyplot as plt
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    import qvsym
    from qvsym.plotting.signals import plot_simulation_overview

    curve = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=1)
    ax = curve.plot()
    assert isinstance(ax, Axes) and ax.get_xlabel().endswith("(rad/s)") and "(m)" in ax.get_ylabel()
    assert {ln.get_linestyle() for ln in ax.lines if ln.get_label() in ("stable", "unstable")} == {"-", "--"}
    fig, given = plt.subplots()
    assert curve.plot(ax=given) is given and len(given.lines) > 2
    sim = qvsym.simulate("duffing", 1.0, periods=5, steps_per_period=32, backend="numpy")   # no JIT: the figure is under test
    assert sim.plot(ax=given) is given
    assert isinstance(plot_simulation_overview(sim), Figure)
    plt.close("all")


def test_phase_portrait_tick_labels_do_not_overlap():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from qvsym.plotting.signals import plot_phase_portrait

    th = np.linspace(0, 2 * np.pi, 400)
    fig, axes = plt.subplots(1, 3, figsize=(9, 3))      # a panel as narrow as in the classification figure
    ax = plot_phase_portrait(0.01234 + 0.00321 * np.cos(th), 0.2345 * np.sin(th), ax=axes[1])
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for axis in (ax.xaxis, ax.yaxis):
        boxes = [t.get_window_extent(renderer) for t in axis.get_ticklabels() if t.get_visible() and t.get_text()]
        assert len(boxes) >= 3
        for a, b in zip(boxes, boxes[1:]):
            assert not a.overlaps(b), [t.get_text() for t in axis.get_ticklabels()]
    plt.close(fig)


def test_an_unconverged_bifurcation_is_marked_in_the_plot():
    import matplotlib.pyplot as plt

    import qvsym
    from qvsym.plotting.curve import UNCONVERGED_LABEL

    c = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=1)
    assert any(b.converged is False for b in c.bifurcations)
    ax = c.plot()
    assert UNCONVERGED_LABEL in [t.get_text() for t in ax.get_legend().get_texts()]
    plt.close("all")

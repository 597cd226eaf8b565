"""``qvsym reproduce``: the seed paper's study on the quarter-vehicle model, as a report.

The report (report.md and a self-contained report.html, figures as PNG and PDF, data as
JSON) is rewritten after every section, so an interrupted run keeps what it computed. A
section that fails numerically is reported in the report and the run goes on; the exit
status is then 1.

Study parameters. The paper's model section is lost; the model is the reconstruction of
docs/design.md section 1. With its default exciter (me = 5.5 kg m) the force me w^2 grows
faster than linear damping can bound the hardening backbone (the upper branch of the
single-harmonic relation ends only if c1 > sqrt(3/4 k3 me^2 / m) = 669 N s/m), so the
primary resonance never turns back and shows no jump down in any finite range. The
frequency-response studies therefore use me = 1.5 kg m (documented in the report), where
the classic hardening S-curve with two folds appears at the default damping.
"""

from __future__ import annotations

import sys
import time
import traceback
from pathlib import Path

import numpy as np

from qvsym.errors import QvsymError
from qvsym.model.catalog import load_model
from qvsym.studies.design_sections import section_design_chart, section_modes
from qvsym.studies.paper_dynamics import section_basins, section_bifurcation, section_time_domain
from qvsym.studies.paper_route import section_route
from qvsym.studies.paper_frequency import (
    section_damping,
    section_exciter,
    section_hysteresis,
    section_model,
    section_period_doubling,
    section_superharmonic,
    section_verification,
)
from qvsym.studies.report import Report, Section

__all__ = ["reproduce", "STUDY_BASE", "Report", "SECTIONS", "study_context"]


#: Parameter overrides of the frequency-response studies (see the module docstring).
STUDY_BASE = {"me": 1.5}


SECTIONS = [section_model, section_damping, section_exciter, section_hysteresis, section_superharmonic,
            section_verification, section_period_doubling, section_time_domain, section_bifurcation,
            section_route, section_basins, section_design_chart, section_modes]


def study_context(quick):
    model = load_model("quarter-vehicle")
    return {
        "model": model,
        "base": model.with_params(**STUDY_BASE),
        "quick": quick,
        "H": 5 if quick else 7,
        "omega": (0.5, 25.0),
        "c1_values": [200.0, 250.0, 400.0, 800.0],
        "me_values": [0.5, 1.0, 1.5, 1.8],
    }


def reproduce(out, quick=False, progress=True, sections=None) -> Report:
    """Run the study and write the report into ``out``; returns the Report.

    A section that raises a numerical error is recorded (with its message) and the run
    continues; the report is rewritten after every section.
    """
    rep = Report(Path(out), quick)
    ctx = study_context(quick)
    chosen = [f for f in SECTIONS if sections is None or f.__name__.removeprefix("section_") in sections]
    bar = None
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(chosen), desc="reproduce", unit="section", file=sys.stderr)
    import matplotlib

    from qvsym.plotting.style import STYLE

    for fn in chosen:
        t0 = time.perf_counter()
        name = fn.__name__.removeprefix("section_")
        if bar:
            bar.set_postfix_str(name)
        try:
            with matplotlib.rc_context(STYLE):   # one style for every figure of the report
                sec = fn(rep, ctx)
        except (QvsymError, np.linalg.LinAlgError, FloatingPointError, ArithmeticError) as exc:
            sec = Section(name, name.replace("_", " ").capitalize())
            sec.error = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
        except Exception as exc:  # keep the rest of the report; the traceback goes to the log
            sec = Section(name, name.replace("_", " ").capitalize())
            sec.error = f"internal error {type(exc).__name__}: {exc}"
            traceback.print_exc(file=sys.stderr)
        sec.seconds = time.perf_counter() - t0
        rep.sections.append(sec)
        rep.write()
        if bar:
            bar.update(1)
    if bar:
        bar.close()
    return rep

"""The report of a study: sections of text, tables and figures, written as report.md and a
self-contained report.html (figures as PNG and PDF, data as JSON) after every section, so an
interrupted run keeps what it computed."""

from __future__ import annotations

import base64
import html
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from qvsym.atomic import write_text_atomic

__all__ = ["Section", "Report", "INTRO", "params_text", "html_table", "json_default"]


@dataclass
class Section:
    """One report section: blocks ('p', text) | ('table', header, rows) | ('fig', stem, caption)."""

    key: str
    title: str
    blocks: list = field(default_factory=list)
    phenomena: list = field(default_factory=list)   # rows: (phenomenon, parameters, evidence)
    seconds: float = 0.0
    error: str | None = None

    def p(self, text):
        self.blocks.append(("p", text))

    def table(self, header, rows):
        self.blocks.append(("table", list(header), [list(r) for r in rows]))

    def fig(self, stem, caption):
        self.blocks.append(("fig", stem, caption))


@dataclass
class Report:
    """Where and how a report is written; ``sections`` fill as the run goes."""

    out: Path
    quick: bool
    sections: list = field(default_factory=list)
    started: float = field(default_factory=time.perf_counter)

    def __post_init__(self):
        self.out = Path(self.out)
        (self.out / "figures").mkdir(parents=True, exist_ok=True)
        (self.out / "data").mkdir(parents=True, exist_ok=True)

    # -------------------------------------------------------------- outputs
    def save_figure(self, fig, stem):
        """Write ``fig`` as figures/<stem>.pdf and .png; return ``stem`` (for :meth:`Section.fig`)."""
        from qvsym.plotting.style import save_figure

        save_figure(fig, self.out / "figures" / f"{stem}.pdf", close=False)
        save_figure(fig, self.out / "figures" / f"{stem}.png")
        return stem

    def save_data(self, stem, data):
        text = json.dumps(data, sort_keys=True, indent=1, default=json_default) + "\n"
        write_text_atomic(self.out / "data" / f"{stem}.json", text)
        return f"data/{stem}.json"

    def write(self):
        write_text_atomic(self.out / "report.md", self.markdown())
        write_text_atomic(self.out / "report.html", self.html())

    # -------------------------------------------------------------- rendering
    def _phenomena(self):
        rows, seen = [], set()
        for s in self.sections:
            for row in s.phenomena:
                key = (row[0], row[2])   # the same finding reached by two studies is listed once
                if key not in seen:
                    seen.add(key)
                    rows.append(row)
        return rows

    def markdown(self):
        out = ["# qvsym reproduce: nonlinear dynamics of a quarter vehicle with external periodic excitation", ""]
        out += [INTRO, ""]
        for s in self.sections:
            out += [f"## {s.title}", ""]
            if s.error:
                out += [f"**This section failed:** {s.error}", ""]
            for b in s.blocks:
                if b[0] == "p":
                    out += [b[1], ""]
                elif b[0] == "table":
                    out += ["| " + " | ".join(b[1]) + " |", "|" + "---|" * len(b[1])]
                    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in b[2]]
                    out += [""]
                else:
                    out += [f"![{b[2]}](figures/{b[1]}.png)", "", f"*{b[2]}* ([PDF](figures/{b[1]}.pdf))", ""]
            out += [f"<sub>section time {s.seconds:.1f} s</sub>", ""]
        rows = self._phenomena()
        out += ["## Phenomena found", ""]
        if rows:
            out += ["| phenomenon | parameters | evidence |", "|---|---|---|"]
            out += [f"| {a} | {b} | {c} |" for a, b, c in rows]
        else:
            out += ["(none yet)"]
        total = time.perf_counter() - self.started
        out += ["", f"Total run time {total:.1f} s ({'quick' if self.quick else 'full'} mode)."]
        return "\n".join(out) + "\n"

    def html(self):
        parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>qvsym reproduce</title>",
                 "<style>body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}"
                 "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:2px 6px;font-size:90%}"
                 "img{max-width:100%}figcaption{font-style:italic;font-size:90%}</style></head><body>",
                 "<h1>qvsym reproduce: nonlinear dynamics of a quarter vehicle with external periodic excitation</h1>",
                 f"<p>{html.escape(INTRO)}</p>"]
        for s in self.sections:
            parts.append(f"<h2>{html.escape(s.title)}</h2>")
            if s.error:
                parts.append(f"<p><b>This section failed:</b> {html.escape(s.error)}</p>")
            for b in s.blocks:
                if b[0] == "p":
                    parts.append(f"<p>{html.escape(b[1])}</p>")
                elif b[0] == "table":
                    parts.append(html_table(b[1], b[2]))
                else:
                    png = self.out / "figures" / f"{b[1]}.png"
                    data = base64.b64encode(png.read_bytes()).decode() if png.exists() else ""
                    parts.append(f"<figure><img alt='{html.escape(b[2])}' src='data:image/png;base64,{data}'>"
                                 f"<figcaption>{html.escape(b[2])}</figcaption></figure>")
        parts.append("<h2>Phenomena found</h2>")
        parts.append(html_table(["phenomenon", "parameters", "evidence"], self._phenomena()))
        parts.append("</body></html>")
        return "\n".join(parts) + "\n"


def html_table(header, rows):
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    raise TypeError(type(obj).__name__)


INTRO = ("This report reruns the study of 'Nonlinear dynamic analysis of a quarter vehicle system with "
          "external periodic excitation' with qvsym. The paper's own model section is lost; the model used here "
          "is qvsym's reconstruction (docs/design.md section 1): m x'' + c1 x' + c2 x'^2 + k1 x + k2 x^2 + k3 x^3 = "
          "me w^2 cos(w t), x the combined tire and suspension deflection, the force that of a "
          "double-eccentric-shaft exciter. Periodic responses come from exact closed-form incremental harmonic "
          "balance (IHBM) with pseudo-arclength continuation and Hill stability; every periodic answer is "
          "checkable by Newmark time integration, which also gives the non-periodic motions.")


def params_text(model, keys=None):
    p = model.params
    units = dict(model.units)
    keys = keys or list(p)
    return ", ".join(f"{k} = {p[k]:g} {units.get(k, '')}".rstrip() for k in keys)

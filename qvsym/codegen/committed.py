"""The modules committed in ``generated/``: which they are, how they are written
(``qvsym generate --all``) and how they are checked against a fresh generation (``qvsym
generate --check`` and the drift test).
"""

from __future__ import annotations

from pathlib import Path

from qvsym.codegen.naming import module_name
from qvsym.codegen.second_order_writer import second_order_module_source
from qvsym.codegen.writer import harmonic_list, harmonic_module_source, time_module_source, write_atomic
from qvsym.model.core import Model
from qvsym.model.eom import derive_equations

__all__ = ["COMMITTED", "COMMITTED_SECOND_ORDER", "PACKAGE_INIT", "committed_sources", "committed_second_order_sources",
           "generate_committed", "check_committed"]


PACKAGE_INIT = (
    '"""Generated numpy modules of the qvsym presets (written by qvsym.codegen; do not edit).\n\n'
    'Installed as the package qvsym.generated. Regenerate with `qvsym generate --all`;\n'
    '`qvsym generate --check` proves the files match the generator."""\n'
)


#: The modules committed in generated/: preset -> {subharmonic v: [H, ...]}.
COMMITTED = {
    "quarter-vehicle": {1: [1, 3, 5, 7, 10], 2: [2, 6, 10, 14]},  # v = 2, H = 14: period doubling at H = 7
    "duffing": {1: [1, 3, 5, 7, 10]},
    "quarter-car-2dof": {1: [1, 3, 5, 7]},
    "quarter-car-2dof-exciter": {1: [3, 5]},  # what the Neimark-Sacker example and its tests use
    "half-car-4dof": {1: [1, 3, 5]},
}


#: The second-order companions committed in generated/, so that loci need no SymPy on first
#: use: preset -> {subharmonic v: [H, ...]}. Fold and Neimark-Sacker loci at H use the v = 1
#: module at H; period-doubling loci of a v = 1 branch with H harmonics also the v = 2 module
#: with 2 H harmonics. Committed: the default H = 5 of `qvsym loci` for the presets with loci
#: in the docs, quarter-vehicle's fold and period-doubling loci also at H = 3 and 7, duffing
#: (small files) at H = 1 to 7. Not half-car-4dof (its H = 5 companion alone would add ~1 MB).
COMMITTED_SECOND_ORDER = {
    "quarter-vehicle": {1: [3, 5, 7], 2: [6, 10, 14]},
    "duffing": {1: [1, 3, 5, 7]},
    "quarter-car-2dof": {1: [5]},
    "quarter-car-2dof-exciter": {1: [3, 5]},
}


def generate_committed(model: Model, harmonics=None, subharmonic: int = 1, out_dir=None) -> list:
    """Write committed-style modules (plain names, preset regeneration command) of a preset
    into ``out_dir`` (default the checkout's generated/), as ``qvsym generate --all`` does.
    Every text is built before the first file is written."""
    from qvsym.codegen.naming import source_generated_dir

    out = Path(out_dir) if out_dir is not None else source_generated_dir()
    eom = derive_equations(model)
    texts = [(out / (module_name(model) + ".py"), time_module_source(model, eom))]
    for H in harmonic_list(harmonics):
        texts.append((out / (module_name(model, H, subharmonic) + ".py"),
                      harmonic_module_source(model, H, subharmonic, eom)))
    init = out / "__init__.py"
    if not init.exists():
        write_atomic(init, PACKAGE_INIT)
    return [write_atomic(path, text) for path, text in texts]


def committed_sources():
    """Yield (file name, expected text) of every committed module, regenerated in memory."""
    from qvsym.model.catalog import load_model

    for name, by_v in COMMITTED.items():
        model = load_model(name)
        eom = derive_equations(model)
        yield module_name(model) + ".py", time_module_source(model, eom)
        for v, hs in by_v.items():
            for H in hs:
                yield module_name(model, H, v) + ".py", harmonic_module_source(model, H, v, eom)
    yield from committed_second_order_sources()


def committed_second_order_sources():
    """Yield (file name, expected text) of every committed second-order module."""
    from qvsym.codegen.naming import second_order_name
    from qvsym.model.catalog import load_model

    for name, by_v in COMMITTED_SECOND_ORDER.items():
        model = load_model(name)
        eom = derive_equations(model)
        for v, hs in by_v.items():
            for H in hs:
                yield second_order_name(model, H, v) + ".py", second_order_module_source(model, H, v, eom)


def check_committed(directory=None):
    """Names of committed modules that are missing or differ from a fresh generation, and
    of files in ``directory`` that the generator would not write."""
    from qvsym.codegen.naming import source_generated_dir

    d = Path(directory) if directory is not None else source_generated_dir()
    stale, expected = [], set()
    for fname, text in committed_sources():
        expected.add(fname)
        path = d / fname
        if not path.is_file() or path.read_bytes() != text.encode("utf-8"):
            stale.append(fname)
    init = d / "__init__.py"
    if not init.is_file() or init.read_text(encoding="utf-8") != PACKAGE_INIT:
        stale.append("__init__.py")
    extra = sorted(p.name for p in d.glob("*.py") if p.name not in expected and p.name != "__init__.py")
    return stale, extra

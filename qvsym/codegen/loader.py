"""Finding, checking and loading generated modules (no SymPy on this path).

Search order for a model's module ``<stem>_h<H>[_nu<v>]`` (or ``<stem>_time``):

1. the committed modules of ``generated/`` (installed as ``qvsym.generated``, or the source
   tree's ``generated/`` folder when running from a checkout);
2. the user module folder (:func:`qvsym.codegen.naming.user_dir`: ``$QVSYM_GENERATED`` if set,
   else the cache ``$QVSYM_CACHE_DIR``, ``$XDG_CACHE_HOME/qvsym`` or ``~/.cache/qvsym``), where
   file names carry the model fingerprint. ``qvsym generate`` writes there too, so the module
   it writes is the one the solvers load (there is never a second copy).

A module is used only if its recorded fingerprint, kind, H, v, parameter order and generator
version match. The SymPy version in its header is provenance only: the generated code is
plain numpy and does not depend on the SymPy installed next to it (the byte-identical drift
test pins SymPy for the committed modules). A stale or corrupted module is never used
silently: it is regenerated into the user module folder with a message. Writes go through a
temporary file and a rename, so processes that generate the same model at once cannot
corrupt the folder.
"""

from __future__ import annotations

import importlib.util
import logging
from pathlib import Path

from qvsym.codegen.naming import (
    GENERATOR_VERSION,
    check_seal,
    committed_dirs,
    module_name,
    second_order_name,
    user_dir,
    user_module_path,
)
from qvsym.errors import GenerationError

__all__ = ["load_module", "find_module", "module_is_fresh", "time_domain", "load_second_order", "SECOND_ORDER_KIND"]

log = logging.getLogger(__name__)
_LOADED = {}


def _load_file(path: Path):
    path = Path(path)
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    mod = _LOADED.get(key)
    if mod is None:
        check_seal(path)
        spec = importlib.util.spec_from_file_location(f"qvsym.generated.{path.stem}", path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        _LOADED[key] = mod
    return mod


def module_is_fresh(mod, model, harmonics=None, subharmonic=1) -> str | None:
    """None if ``mod`` matches ``model`` (and H, v); otherwise the reason it is stale.

    Compared: fingerprint, kind, generator version, parameter order, H and v. The SymPy
    version that wrote the module is not compared (provenance only)."""
    kind = "time" if harmonics is None else "harmonic"
    checks = [
        ("FINGERPRINT", model.fingerprint, "model fingerprint"),
        ("KIND", kind, "module kind"),
        ("GENERATOR_VERSION", GENERATOR_VERSION, "generator version"),
        ("PARAMETERS", tuple(model.parameter_names), "parameter order"),
    ]
    if harmonics is not None:
        checks += [("HARMONICS", int(harmonics), "H"), ("SUBHARMONIC", int(subharmonic), "v")]
    for attr, want, what in checks:
        have = getattr(mod, attr, None)
        if have != want:
            return f"{what} is {have!r}, expected {want!r}"
    return None


def _first_fresh(paths, stale_reason, fingerprint, reasons, label=""):
    """The first module in ``paths`` for which ``stale_reason(mod)`` is None, or None.

    Broken files and stale modules of the same model are noted in ``reasons`` (``label``
    names the kind of place, e.g. "committed "), then bypassed."""
    for path in paths:
        if not path.is_file():
            continue
        try:
            mod = _load_file(path)
        except Exception as exc:  # a broken file is reported, then bypassed
            reasons.append(f"{path.name}: cannot be loaded ({type(exc).__name__})")
            continue
        why = stale_reason(mod)
        if why is None:
            return mod
        if getattr(mod, "FINGERPRINT", None) == fingerprint:
            reasons.append(f"{label}{path.name} is stale: {why}")
    return None


def _committed(model, name, harmonics, subharmonic, reasons):
    """The fresh committed module ``name`` of ``model``, or None (reasons appended)."""
    return _first_fresh([d / f"{name}.py" for d in committed_dirs()],
                        lambda mod: module_is_fresh(mod, model, harmonics, subharmonic), model.fingerprint, reasons,
                        "committed ")


def find_module(model, harmonics=None, subharmonic=1):
    """Path of the fresh module the solvers would load for ``model``, or None (never generates)."""
    name = module_name(model, harmonics, subharmonic)
    mod = _committed(model, name, harmonics, subharmonic, [])
    if mod is not None:
        return Path(mod.__file__)
    path = user_module_path(model, harmonics, subharmonic)
    if path.is_file():
        try:
            if module_is_fresh(_load_file(path), model, harmonics, subharmonic) is None:
                return path
        except Exception:  # fallback: a broken file is not fresh; load_module reports and rebuilds it
            return None
    return None


def load_module(model, harmonics=None, subharmonic=1, generate=True):
    """Return the fresh generated module of ``model`` (time-domain if ``harmonics`` is None).

    Generates it into the user module folder if no fresh committed or user module exists
    (this step imports SymPy). Raises GenerationError if ``generate`` is False and none is found.
    """
    name = module_name(model, harmonics, subharmonic)
    reasons = []
    mod = _committed(model, name, harmonics, subharmonic, reasons)
    if mod is not None:
        return mod
    path = user_module_path(model, harmonics, subharmonic)
    if path.is_file():
        try:
            mod = _load_file(path)
            why = module_is_fresh(mod, model, harmonics, subharmonic)
        except Exception as exc:  # fallback: 'corrupted' goes into reasons below and the file is rebuilt
            why = f"corrupted ({type(exc).__name__})"
        if why is None:
            return mod
        reasons.append(f"{path.name} in {path.parent} is {why}; rebuilding it")
    if not generate:
        raise GenerationError(
            f"no generated module {name} for model {model.name!r}; run `qvsym generate` for it"
        )
    for r in reasons:
        log.warning("qvsym: %s", r)
    log.warning("qvsym: generating %s for model %r (fingerprint %s) into %s",
                name, model.name, model.fingerprint, path.parent)
    from qvsym.codegen.writer import write_user_module

    write_user_module(model, harmonics, subharmonic, folder=path.parent)
    return _load_file(path)


def time_domain(model):
    """The model's generated time-domain module (mass, force, tangents, ...)."""
    from qvsym.model.catalog import load_model

    return load_module(load_model(model))


#: ``KIND`` of the second-order companion modules (exact second derivatives, for bifurcation loci)
SECOND_ORDER_KIND = "second-order"


def _second_order_is_fresh(mod, model, harmonics, subharmonic):
    """None if the second-order module ``mod`` matches ``model``, H and v; else the reason."""
    checks = [("FINGERPRINT", model.fingerprint, "model fingerprint"), ("KIND", SECOND_ORDER_KIND, "module kind"),
              ("GENERATOR_VERSION", GENERATOR_VERSION, "generator version"),
              ("PARAMETERS", tuple(model.parameter_names), "parameter order"),
              ("HARMONICS", int(harmonics), "H"), ("SUBHARMONIC", int(subharmonic), "v")]
    for attr, want, what in checks:
        have = getattr(mod, attr, None)
        if have != want:
            return f"{what} is {have!r}, expected {want!r}"
    return None


def load_second_order(model, harmonics, subharmonic=1, generate=True):
    """The fresh second-order companion module of ``model`` at H, v (``<stem>_h<H>[_nu<v>]_d2``):
    directional derivatives of dR/dQ, dR/dw, dR/dp and of the velocity Jacobian.

    Same search order and rules as :func:`load_module` (committed folders, then the user
    module folder, never a stale or corrupted module); generates it into the user module
    folder on first use (this step imports SymPy). Raises GenerationError if ``generate`` is False and none is found.
    """
    name = second_order_name(model, harmonics, subharmonic)
    reasons = []
    paths = [d / f"{name}.py" for d in committed_dirs()] + [user_dir() / f"{name}_{model.fingerprint}.py"]
    mod = _first_fresh(paths, lambda mod: _second_order_is_fresh(mod, model, harmonics, subharmonic),
                       model.fingerprint, reasons)
    if mod is not None:
        return mod
    if not generate:
        raise GenerationError(f"no second-order module {name} for model {model.name!r}; run `qvsym generate` for it")
    for r in reasons:
        log.warning("qvsym: %s", r)
    cpath = paths[-1]
    log.warning("qvsym: generating %s for model %r (fingerprint %s) into %s", name, model.name, model.fingerprint,
                cpath.parent)
    from qvsym.codegen.writer import write_atomic
    from qvsym.codegen.second_order_writer import second_order_module_source

    try:
        write_atomic(cpath, second_order_module_source(model, harmonics, subharmonic))
    except OSError as exc:
        raise GenerationError(
            f"cannot write the generated module to {cpath.parent} ({exc.strerror}); "
            "set QVSYM_GENERATED (or QVSYM_CACHE_DIR) to a writable folder"
        ) from None
    return _load_file(cpath)

"""Finding, checking and loading generated modules (no SymPy on this path).

Search order for a model's module ``<stem>_h<H>[_nu<v>]`` (or ``<stem>_time``):

1. the committed modules of ``generated/`` (installed as ``qvsym.generated``, or the source
   tree's ``generated/`` folder when running from a checkout);
2. the user cache (``$QVSYM_CACHE_DIR``, else ``$XDG_CACHE_HOME/qvsym``, else
   ``~/.cache/qvsym``), where modules carry the model fingerprint in their file name.

A module is used only if its recorded fingerprint, kind, H, v, generator version and SymPy
version match; a stale or corrupted one is never used silently: it is regenerated into the
cache with a message. Writes go through a temporary file and a rename, so processes that
generate the same model at once cannot corrupt the cache.
"""

from __future__ import annotations

import functools
import importlib.metadata
import importlib.util
import logging
from pathlib import Path

from qvsym.codegen.naming import (
    GENERATOR_VERSION,
    cache_dir,
    check_seal,
    committed_dirs,
    module_name,
    second_order_name,
)
from qvsym.errors import GenerationError

__all__ = ["load_module", "module_is_fresh", "time_domain", "load_second_order", "SECOND_ORDER_KIND"]

log = logging.getLogger(__name__)
_LOADED = {}


@functools.lru_cache(maxsize=1)
def _sympy_version():
    # read once per process: the metadata lookup costs milliseconds on every module load
    try:
        return importlib.metadata.version("sympy")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover
        return None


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
    """None if ``mod`` matches ``model`` (and H, v); otherwise the reason it is stale."""
    kind = "time" if harmonics is None else "harmonic"
    checks = [
        ("FINGERPRINT", model.fingerprint, "model fingerprint"),
        ("KIND", kind, "module kind"),
        ("GENERATOR_VERSION", GENERATOR_VERSION, "generator version"),
        ("SYMPY_VERSION", _sympy_version(), "SymPy version"),
        ("PARAMETERS", tuple(model.parameter_names), "parameter order"),
    ]
    if harmonics is not None:
        checks += [("HARMONICS", int(harmonics), "H"), ("SUBHARMONIC", int(subharmonic), "v")]
    for attr, want, what in checks:
        have = getattr(mod, attr, None)
        if have != want:
            return f"{what} is {have!r}, expected {want!r}"
    return None


def load_module(model, harmonics=None, subharmonic=1, generate=True):
    """Return the fresh generated module of ``model`` (time-domain if ``harmonics`` is None).

    Generates it into the user cache if no fresh committed or cached module exists
    (this step imports SymPy). Raises GenerationError if ``generate`` is False and none is found.
    """
    name = module_name(model, harmonics, subharmonic)
    reasons = []
    for d in committed_dirs():
        path = d / f"{name}.py"
        if path.is_file():
            try:
                mod = _load_file(path)
            except Exception as exc:  # a broken committed file is reported, then bypassed
                reasons.append(f"{path.name}: cannot be loaded ({type(exc).__name__})")
                continue
            why = module_is_fresh(mod, model, harmonics, subharmonic)
            if why is None:
                return mod
            if getattr(mod, "FINGERPRINT", None) == model.fingerprint:
                reasons.append(f"committed {path.name} is stale: {why}")
    cpath = cache_dir() / f"{name}_{model.fingerprint}.py"
    if cpath.is_file():
        try:
            mod = _load_file(cpath)
            why = module_is_fresh(mod, model, harmonics, subharmonic)
        except Exception as exc:
            why = f"corrupted ({type(exc).__name__})"
        if why is None:
            return mod
        reasons.append(f"cached {cpath.name} is {why}; rebuilding it")
    if not generate:
        raise GenerationError(
            f"no generated module {name} for model {model.name!r}; run `qvsym generate` for it"
        )
    for r in reasons:
        log.warning("qvsym: %s", r)
    log.warning("qvsym: generating %s for model %r (fingerprint %s) into %s",
                name, model.name, model.fingerprint, cpath.parent)
    from qvsym.codegen.writer import (
        harmonic_module_source,
        time_module_source,
        write_atomic,
    )

    text = time_module_source(model) if harmonics is None else harmonic_module_source(model, harmonics, subharmonic)
    try:
        write_atomic(cpath, text)
    except OSError as exc:
        raise GenerationError(
            f"cannot write the generated module to {cpath.parent} ({exc.strerror}); set QVSYM_CACHE_DIR to a writable folder"
        ) from None
    return _load_file(cpath)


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
              ("SYMPY_VERSION", _sympy_version(), "SymPy version"),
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
    cache, never a stale or corrupted module); generates it into the cache on first use
    (this step imports SymPy). Raises GenerationError if ``generate`` is False and none is found.
    """
    name = second_order_name(model, harmonics, subharmonic)
    reasons = []
    paths = [d / f"{name}.py" for d in committed_dirs()] + [cache_dir() / f"{name}_{model.fingerprint}.py"]
    for path in paths:
        if not path.is_file():
            continue
        try:
            mod = _load_file(path)
        except Exception as exc:  # a broken file is reported, then bypassed
            reasons.append(f"{path.name}: cannot be loaded ({type(exc).__name__}); rebuilding it")
            continue
        why = _second_order_is_fresh(mod, model, harmonics, subharmonic)
        if why is None:
            return mod
        if getattr(mod, "FINGERPRINT", None) == model.fingerprint:
            reasons.append(f"{path.name} is stale: {why}")
    if not generate:
        raise GenerationError(f"no second-order module {name} for model {model.name!r}; run `qvsym generate` for it")
    for r in reasons:
        log.warning("qvsym: %s", r)
    cpath = paths[-1]
    log.warning("qvsym: generating %s for model %r (fingerprint %s) into %s", name, model.name, model.fingerprint,
                cpath.parent)
    from qvsym.codegen.writer import second_order_module_source, write_atomic

    try:
        write_atomic(cpath, second_order_module_source(model, harmonics, subharmonic))
    except OSError as exc:
        raise GenerationError(
            f"cannot write the generated module to {cpath.parent} ({exc.strerror}); set QVSYM_CACHE_DIR to a writable folder"
        ) from None
    return _load_file(cpath)

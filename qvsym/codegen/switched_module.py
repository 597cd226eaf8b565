"""Finding, checking and loading the generated switched-force module of a model.

``<stem>_piecewise`` (:mod:`qvsym.codegen.switched`) lives where the model's other generated
modules live: committed next to them in ``generated/`` for a preset, else in the user module
folder with the fingerprint in its name. It is used only when its fingerprint, kind,
generator version and parameter order match; otherwise it is generated (this step imports
SymPy). Loading a fresh module imports no SymPy.
"""

from __future__ import annotations

import importlib.util
import logging
from pathlib import Path

from qvsym.codegen.naming import (
    GENERATOR_VERSION, PIECEWISE_FORMAT, PIECEWISE_KIND, check_seal, committed_dirs, switched_name, user_dir,
)
from qvsym.errors import GenerationError

__all__ = ["load_switched", "switched_is_fresh"]

log = logging.getLogger(__name__)

_LOADED = {}


def switched_is_fresh(mod, model):
    """None if ``mod`` is the switched-force module of ``model``; else why not."""
    for attr, want, what in (("FINGERPRINT", model.fingerprint, "model fingerprint"),
                             ("KIND", PIECEWISE_KIND, "module kind"),
                             ("GENERATOR_VERSION", GENERATOR_VERSION, "generator version"),
                             ("PARAMETERS", tuple(model.parameter_names), "parameter order"),
                             ("PIECEWISE_FORMAT", PIECEWISE_FORMAT, "format")):
        have = getattr(mod, attr, None)
        if have != want:
            return f"{what} is {have!r}, expected {want!r}"
    return None


def _load(path):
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


def load_switched(model, generate=True):
    """The fresh switched-force module of ``model`` (generated into the user module folder
    on first use). Its ``SWITCHED`` is False (and ``REASON`` says why) for a model outside
    the switched class.

    Raises
    ------
    GenerationError
        ``generate`` is False and no fresh module exists, or the folder is not writable.
    """
    name = switched_name(model)
    paths = [d / f"{name}.py" for d in committed_dirs()] + [user_dir() / f"{name}_{model.fingerprint}.py"]
    for path in paths:
        if path.is_file():
            try:
                mod = _load(Path(path))
            except Exception as exc:  # fallback: a broken file is reported, then rebuilt
                log.warning("qvsym: %s cannot be loaded (%s); rebuilding it", path.name, type(exc).__name__)
                continue
            if switched_is_fresh(mod, model) is None:
                return mod
    if not generate:
        raise GenerationError(f"no generated module {name} for model {model.name!r}; run `qvsym generate` for it")
    from qvsym.codegen.switched import piecewise_module_source
    from qvsym.codegen.writer import write_atomic

    target = paths[-1]
    log.warning("qvsym: generating %s for model %r (fingerprint %s) into %s", name, model.name, model.fingerprint,
                target.parent)
    text = piecewise_module_source(model)
    try:
        write_atomic(target, text)
    except OSError as exc:
        raise GenerationError(f"cannot write the generated module to {target.parent} ({exc.strerror}); "
                              "set QVSYM_GENERATED (or QVSYM_CACHE_DIR) to a writable folder") from None
    return _load(target)

"""Names and places of generated modules, and their integrity seal.

One rule for where generated code lives:

- the committed modules of the presets (the table ``COMMITTED`` of the writer) are in
  ``generated/`` (installed as ``qvsym.generated``), named ``<stem>_h<H>[_nu<v>].py`` and
  ``<stem>_time.py``; only ``qvsym generate --all`` (or the regeneration command of one of
  them, in a checkout) writes there;
- every other module (a user's model, a preset at another H) is written to the *user module
  folder* :func:`user_dir`: the folder named by ``$QVSYM_GENERATED`` (``--generated DIR`` on
  the command line) if set, else the cache :func:`cache_dir`. There the file name carries the
  model fingerprint, ``<stem>_h<H>_<fingerprint>.py``, next to the model it was generated
  from, ``<stem>_<fingerprint>.model.toml``, which the regeneration command in the module's
  header names. ``qvsym generate`` writes exactly the file that the solvers then load.

Shared by the writer (which names, seals and writes modules) and the loader (which finds
and checks them); it imports neither.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from qvsym.errors import GenerationError

__all__ = ["GENERATOR_VERSION", "SEAL_PREFIX", "GENERATED_ENV", "module_name", "seal", "check_seal",
           "source_generated_dir", "is_checkout", "committed_dirs", "cache_dir", "user_dir", "user_module_path",
           "model_file_path", "second_order_name", "PIECEWISE_KIND", "PIECEWISE_FORMAT", "switched_name"]

#: Environment variable naming the folder of a user's generated modules (``--generated DIR``).
GENERATED_ENV = "QVSYM_GENERATED"

#: Bumped whenever the generator's output changes for the same model, H and v.
GENERATOR_VERSION = 1

#: ``KIND`` of the switched-force modules (:mod:`qvsym.codegen.switched`)
PIECEWISE_KIND = "piecewise"
#: bumped whenever the text of the switched-force modules changes (older ones are rebuilt)
PIECEWISE_FORMAT = 2


def switched_name(model) -> str:
    """``bump_stop_piecewise``: the switched-force module of a model."""
    return f"{model.module_stem}_piecewise"


def module_name(model, harmonics=None, subharmonic=1) -> str:
    """``quarter_vehicle_time``, ``quarter_vehicle_h5`` or ``quarter_vehicle_h5_nu2``."""
    stem = model.module_stem
    if harmonics is None:
        return f"{stem}_time"
    return f"{stem}_h{int(harmonics)}" + (f"_nu{int(subharmonic)}" if int(subharmonic) != 1 else "")


def second_order_name(model, harmonics, subharmonic=1) -> str:
    """``quarter_vehicle_h5_d2``: the second-order companion of ``module_name(model, H, v)``."""
    return module_name(model, harmonics, subharmonic) + "_d2"


def is_checkout() -> bool:
    """True when qvsym runs from a source checkout (an editable install), whose
    ``generated/`` folder is the one under version control."""
    here = Path(__file__).resolve().parent.parent  # the qvsym package
    return (here.parent / "pyproject.toml").exists() and (here.parent / "generated").is_dir()


def source_generated_dir() -> Path:
    """The folder of the committed modules: the checkout's generated/, else the installed
    ``qvsym/generated``."""
    here = Path(__file__).resolve().parent.parent  # the qvsym package
    return here.parent / "generated" if is_checkout() else here / "generated"


def committed_dirs() -> list:
    """Folders of committed (preset) modules: the installed ``qvsym/generated`` and a checkout's ``generated/``."""
    here = Path(__file__).resolve().parent.parent  # the qvsym package
    dirs = []
    for d in (here / "generated", here.parent / "generated" if is_checkout() else None):
        if d is not None and d.is_dir() and d not in dirs:
            dirs.append(d)
    return dirs


def cache_dir() -> Path:
    """The user cache of generated modules: ``$QVSYM_CACHE_DIR``, else ``$XDG_CACHE_HOME/qvsym``, else ``~/.cache/qvsym``."""
    env = os.environ.get("QVSYM_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "qvsym"


def user_dir() -> Path:
    """The folder of generated modules that are not committed: ``$QVSYM_GENERATED`` if set,
    else :func:`cache_dir`. The loader reads and writes only this folder for them."""
    env = os.environ.get(GENERATED_ENV)
    return Path(env).expanduser().resolve() if env else cache_dir()


def user_module_path(model, harmonics=None, subharmonic=1, folder=None) -> Path:
    """``<folder>/<module name>_<fingerprint>.py``, folder :func:`user_dir` by default."""
    d = Path(folder) if folder is not None else user_dir()
    return d / f"{module_name(model, harmonics, subharmonic)}_{model.fingerprint}.py"


def model_file_path(model, folder=None) -> Path:
    """``<folder>/<stem>_<fingerprint>.model.toml``: the model a user module was generated from."""
    d = Path(folder) if folder is not None else user_dir()
    return d / f"{model.module_stem}_{model.fingerprint}.model.toml"


SEAL_PREFIX = "# qvsym-sha256: "


def seal(text: str) -> str:
    """Append the integrity line: the SHA-256 of everything before it."""
    return text + SEAL_PREFIX + hashlib.sha256(text.encode("utf-8")).hexdigest() + "\n"


def check_seal(path: Path):
    """Raise GenerationError if the file's last line is not the SHA-256 of the rest."""
    data = path.read_bytes()
    head, sep, tail = data.rpartition(SEAL_PREFIX.encode())
    if not sep or tail.strip() != hashlib.sha256(head).hexdigest().encode():
        raise GenerationError(f"{path.name} fails its integrity check (truncated or edited)")

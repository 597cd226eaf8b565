"""Names and places of generated modules, and their integrity seal.

Shared by the writer (which names, seals and writes modules) and the loader (which finds
and checks them); it imports neither.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from qvsym.errors import GenerationError

__all__ = ["GENERATOR_VERSION", "SEAL_PREFIX", "module_name", "seal", "check_seal", "source_generated_dir",
           "committed_dirs", "cache_dir", "second_order_name"]

#: Bumped whenever the generator's output changes for the same model, H and v.
GENERATOR_VERSION = 1


def module_name(model, harmonics=None, subharmonic=1) -> str:
    """``quarter_vehicle_time``, ``quarter_vehicle_h5`` or ``quarter_vehicle_h5_nu2``."""
    stem = model.module_stem
    if harmonics is None:
        return f"{stem}_time"
    return f"{stem}_h{int(harmonics)}" + (f"_nu{int(subharmonic)}" if int(subharmonic) != 1 else "")


def second_order_name(model, harmonics, subharmonic=1) -> str:
    """``quarter_vehicle_h5_d2``: the second-order companion of ``module_name(model, H, v)``."""
    return module_name(model, harmonics, subharmonic) + "_d2"


def source_generated_dir() -> Path:
    """Where ``qvsym generate`` writes by default: the checkout's generated/ if there is one."""
    here = Path(__file__).resolve().parent.parent  # the qvsym package
    repo = here.parent / "generated"
    if (here.parent / "pyproject.toml").exists():
        return repo
    return here / "generated"


def committed_dirs() -> list:
    """Folders of committed (preset) modules: the installed ``qvsym/generated`` and a checkout's ``generated/``."""
    here = Path(__file__).resolve().parent.parent  # the qvsym package
    dirs = []
    for d in (here / "generated", here.parent / "generated"):
        if d.is_dir() and d not in dirs:
            dirs.append(d)
    return dirs


def cache_dir() -> Path:
    """The user cache of generated modules: ``$QVSYM_CACHE_DIR``, else ``$XDG_CACHE_HOME/qvsym``, else ``~/.cache/qvsym``."""
    env = os.environ.get("QVSYM_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "qvsym"


SEAL_PREFIX = "# qvsym-sha256: "


def seal(text: str) -> str:
    """Append the integrity line: the SHA-256 of everything before it."""
    return text + SEAL_PREFIX + hashlib.sha256(text.encode("utf-8")).hexdigest() + "\n"


def check_seal(path: Path):
    data = path.read_bytes()
    head, sep, tail = data.rpartition(SEAL_PREFIX.encode())
    if not sep or tail.strip() != hashlib.sha256(head).hexdigest().encode():
        raise GenerationError(f"{path.name} fails its integrity check (truncated or edited)")

"""Finding a model by name: a preset, or the path of a TOML model file."""

from __future__ import annotations

from pathlib import Path

from qvsym.errors import ModelError
from qvsym.model.core import Model
from qvsym.model.toml_format import model_from_toml

__all__ = ["load_model"]


def load_model(name_or_path) -> Model:
    """Return a preset by name (``quarter-vehicle``, ``duffing``, ``quarter-car-2dof``,
    ``quarter-car-2dof-exciter``, ``half-car-4dof``) or the model in a TOML file."""
    from qvsym.model.presets import PRESETS

    if isinstance(name_or_path, Model):
        return name_or_path
    key = str(name_or_path)
    if key in PRESETS:
        return PRESETS[key]()
    path = Path(key)
    if path.suffix.lower() == ".toml" or path.exists():
        if not path.is_file():
            raise ModelError(f"model file {key} does not exist")
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise ModelError(f"cannot read model file {key}: {exc.strerror}") from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ModelError(f"model file {key} is not UTF-8 text: give a TOML model file") from None
        if not text.strip():
            raise ModelError(f"model file {key} is empty: see the model file format in README")
        return model_from_toml(text, source=key)
    raise ModelError(
        f"unknown model {key!r}: give a preset ({', '.join(PRESETS)}) or the path of a .toml model file"
    )

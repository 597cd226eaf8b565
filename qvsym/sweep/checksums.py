"""Digests that tie a store to its sweep: the specification's digest and the chunk checksums."""

from __future__ import annotations

import hashlib
import json

import numpy as np

__all__ = ["canonical_json", "spec_digest", "first_difference", "payload_checksum"]



def canonical_json(obj) -> str:
    """JSON with sorted keys and no whitespace: the same object always gives the same text."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def spec_digest(spec_json: dict) -> str:
    """SHA-256 (hex) of the canonical JSON of a sweep specification."""
    return hashlib.sha256(canonical_json(spec_json).encode()).hexdigest()


def first_difference(a, b, path=""):
    """Dotted path of the first place where two JSON-like objects differ, or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            where = f"{path}.{key}" if path else str(key)
            if key not in a or key not in b:
                return where
            d = first_difference(a[key], b[key], where)
            if d is not None:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path} (length {len(a)} != {len(b)})"
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{path}[{i}]")
            if d is not None:
                return d
        return None
    return None if a == b else path


def payload_checksum(arrays: dict) -> str:
    """SHA-256 over the names, dtypes, shapes and bytes of ``arrays`` (sorted by name)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()

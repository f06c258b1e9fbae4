"""
A SHA-256 of a payload's content, stored in model files and checkpoints and checked on load.

Neither a safetensors file nor ``torch.save``'s zip archive carries a checksum its reader
verifies: a flipped byte in a tensor's data loads silently as another number (measured on
``torch.save`` files: 11 of 12 copies of a model with 20 random byte flips loaded and evaluated
to other fronts).  So the writer stores a digest of what it saved, computed over a canonical
form of the content (not the file's bytes, which depend on the library version), and every
reader recomputes it.  Torch tensors (checkpoints, version 2 model files) and numpy arrays of
the same values give the same digest, and this module imports no torch.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

DIGEST_KEY = "content_sha256"


def content_digest(payload: Any) -> str:
    """
    Return the SHA-256 of ``payload``: nested dicts, lists, tensors, arrays and scalars.

    Dicts are walked in key order; a tensor or array contributes its dtype, shape and bytes;
    everything else its JSON text.  Types are part of the hash, so ``1`` and ``1.0`` differ.
    """
    sha = hashlib.sha256()
    _feed(sha, payload)
    return sha.hexdigest()


def _feed(sha, value: Any) -> None:
    if isinstance(value, dict):
        sha.update(b"{")
        for key in sorted(value, key=str):
            _feed(sha, str(key))
            _feed(sha, value[key])
        sha.update(b"}")
    elif isinstance(value, (list, tuple)):
        sha.update(b"[" if isinstance(value, list) else b"(")
        for item in value:
            _feed(sha, item)
        sha.update(b"]")
    elif _is_torch_tensor(value):  # (checkpoints, version 2 model files; torch not imported)
        _feed_array(sha, value.detach().cpu().contiguous().numpy())
    elif isinstance(value, np.ndarray):  # (not ascontiguousarray: it makes 0-d arrays 1-d)
        _feed_array(sha, value if value.flags.c_contiguous else value.copy(order="C"))
    else:
        text = json.dumps(value.item() if isinstance(value, np.generic) else value)
        sha.update(f"{type(value).__name__}:{text};".encode())


def _feed_array(sha, array: np.ndarray) -> None:
    sha.update(f"array:{array.dtype.str}:{array.shape};".encode())
    sha.update(array.tobytes())


def _is_torch_tensor(value: Any) -> bool:
    return type(value).__module__.startswith("torch") and hasattr(value, "detach")

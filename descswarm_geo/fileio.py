"""File writing with one policy for every output of the package.

Every file is written atomically: to a temporary file in the same directory,
then renamed over the target (:func:`os.replace`), so an interrupted write never
leaves a truncated file and an older complete file is never lost.  JSON is
written with ``allow_nan=False`` (a NaN is an error, not a non-standard token)
and one ``default`` for numpy scalars, arrays and paths.

This module depends on nothing else in the package.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = [
    "atomic_write",
    "json_text",
    "npz_bytes",
    "plain",
    "write_json",
    "write_npz",
    "write_yaml",
    "yaml_text",
]


@contextlib.contextmanager
def atomic_write(path, mode="wb"):
    """Open a temporary file beside ``path``; rename it over ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp makes the file owner-only; give it the permissions of a plain open()
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def json_text(obj, *, indent=2, sort_keys=False) -> str:
    """``obj`` as JSON text with the package's policy: a NaN is an error, numpy and paths converted.

    With ``indent`` (default 2) the text ends with a newline, as the files
    :func:`write_json` writes; ``indent=None`` gives one line without it.

    Examples
    --------
    >>> json_text({"b": np.float64(0.5), "a": [1, 2]}, indent=None, sort_keys=True)
    '{"a": [1, 2], "b": 0.5}'
    """
    text = json.dumps(obj, indent=indent, sort_keys=sort_keys, default=_json_default,
                      allow_nan=False)
    return text if indent is None else text + "\n"


def write_json(path, obj):
    text = json_text(obj)
    with atomic_write(path, "w") as fh:
        fh.write(text)


def npz_bytes(arrays: dict) -> bytes:
    """The bytes of a compressed ``.npz`` of ``arrays`` (what :func:`write_npz` writes)."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def write_npz(path, arrays: dict):
    data = npz_bytes(arrays)
    with atomic_write(path, "wb") as fh:
        fh.write(data)


def plain(obj):
    """``obj`` with numpy scalars and arrays turned into Python numbers and lists."""
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def yaml_text(obj) -> str:
    """``obj`` as YAML text, keys in their order (what :func:`write_yaml` writes)."""
    import yaml

    return yaml.safe_dump(plain(obj), sort_keys=False, default_flow_style=None)


def write_yaml(path, obj):
    text = yaml_text(obj)
    with atomic_write(path, "w") as fh:
        fh.write(text)

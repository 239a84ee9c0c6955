"""File writing with one policy for every output of the package.

Every file is written atomically: to a temporary file in the same directory,
then renamed over the target (:func:`os.replace`), so an interrupted write never
leaves a truncated file and an older complete file is never lost.  JSON is
written with ``allow_nan=False`` (a NaN is an error, not a non-standard token)
and one ``default`` for numpy scalars, arrays and paths.

This module depends only on :mod:`descswarm_geo.errors`.
"""

from __future__ import annotations

import contextlib
import errno
import io
import json
import os
import stat
import tempfile
from pathlib import Path

import numpy as np

from .errors import OutputError, WriteError

__all__ = [
    "atomic_write",
    "check_target",
    "json_text",
    "make_dirs",
    "npz_bytes",
    "output_error",
    "plain",
    "write_json",
    "write_npz",
    "write_yaml",
    "yaml_text",
]


#: errno values that mean "this path cannot be used" (exit 2) rather than "the write failed"
_PATH_ERRNOS = frozenset({errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOTDIR, errno.EEXIST,
                          errno.EISDIR, errno.ENAMETOOLONG, errno.ELOOP})


def _kind(mode) -> str:
    """What a non-regular file is, in words (for messages)."""
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def check_target(path) -> Path:
    """Refuse to write ``path`` unless it is missing or a regular file (a symlink is followed).

    Raises
    ------
    OutputError
        ``path`` is a directory, a device node, a FIFO or a socket (or a
        symlink to one); replacing it would destroy it.
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return path
    except OSError as exc:
        raise output_error(path, exc) from None
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(
            f"{path}: expected a regular file or a new name, got {_kind(st.st_mode)}; "
            f"refusing to replace it"
        )
    return path


def output_error(path, exc: OSError) -> OutputError:
    """The package's error for an ``OSError`` while writing ``path``.

    :class:`~descswarm_geo.errors.OutputError` when the place cannot be
    written (permissions, read-only, a file in the way), else
    :class:`~descswarm_geo.errors.WriteError` (disk full, I/O error).
    """
    reason = exc.strerror or type(exc).__name__
    if exc.errno in _PATH_ERRNOS:
        err = OutputError(f"{path}: cannot write there ({reason})")
    else:
        err = WriteError(f"{path}: writing failed ({reason}); no partial file was left")
    err.errno = exc.errno
    return err


def make_dirs(path) -> Path:
    """``path`` as a directory, created with its parents if missing.

    Raises
    ------
    OutputError
        ``path`` or one of its parents is a file, or it cannot be created.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{path}: expected a directory, got a file")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(f"{path}: expected a directory, but it or a parent is a file") from None
    except OSError as exc:
        if exc.errno == errno.ENOTDIR:
            raise OutputError(f"{path}: cannot create it, a parent is a file") from None
        raise output_error(path, exc) from None
    return path


@contextlib.contextmanager
def atomic_write(path, mode="wb"):
    """Open a temporary file beside ``path``; rename it over ``path`` on success.

    Only a missing ``path`` or a regular file is replaced (:func:`check_target`).
    An ``OSError`` while writing becomes :class:`~descswarm_geo.errors.WriteError`
    (disk full, I/O error) or :class:`~descswarm_geo.errors.OutputError` (the
    place cannot be written); either way the temporary file is removed and an
    earlier ``path`` keeps its complete content.
    """
    path = check_target(path)
    make_dirs(path.parent)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise output_error(path, exc) from None
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp makes the file owner-only; give it the permissions of a plain open()
        os.chmod(tmp, 0o666 & ~_umask())
        check_target(path)  # something may have appeared there while we wrote
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OutputError):
            raise
        raise output_error(path, exc) from None
    except BaseException:
        with contextlib.suppress(OSError):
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
    text = json.dumps(
        obj, indent=indent, sort_keys=sort_keys, default=_json_default, allow_nan=False
    )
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

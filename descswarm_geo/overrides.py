"""The ``--set KEY.PATH=VALUE`` grammar, parsed in one place.

``descswarm run --set`` (one value per key) and ``descswarm sweep --set``
(a list or a range of values per key, :func:`descswarm_geo.sweep.parse_values`)
share this grammar:

* an assignment is ``KEY.PATH=TEXT``, split at the first ``=``;
* a key path is dot-separated keys with ``[i]`` list indices: ``agents[0].descriptor.sigma``;
* a value is YAML (``2``, ``true``, ``[1, 2]``, ``{r: 0.2, R: 2}``), or the text itself
  when it is not valid YAML.

:func:`apply_overrides` writes values into a raw map at their key paths before the
map is checked, so an override is checked exactly like the same key in the file.
"""

from __future__ import annotations

import copy

from .errors import MapError

__all__ = ["apply_overrides", "format_path", "parse_assignment", "parse_overrides", "parse_value",
           "split_path"]


def parse_value(text, *, where="--set value"):
    """One ``--set`` value: ``text`` parsed as YAML, or ``text`` itself if it is not YAML.

    The YAML is read by :func:`descswarm_geo.safeyaml.load`: a duplicate key, a
    recursive alias or a value beyond its size and depth limits is a MapError
    starting with ``where``.

    Examples
    --------
    >>> parse_value("2"), parse_value("[1, 2]"), parse_value("x y"), parse_value("a: [")
    (2, [1, 2], 'x y', 'a: [')
    """
    import yaml

    from .safeyaml import load

    try:
        return load(text, where=where)
    except yaml.YAMLError:
        return text


def split_path(key) -> list:
    """``"a.b[0].c"`` -> ``["a", "b", 0, "c"]``; ValueError if it is not a key path.

    Examples
    --------
    >>> split_path("agents[3].descriptor.sigma")
    ['agents', 3, 'descriptor', 'sigma']
    """
    parts = []
    for piece in str(key).split("."):
        if not piece:
            raise ValueError(f"empty key in {key!r}")
        while "[" in piece:
            head, rest = piece.split("[", 1)
            if head:
                parts.append(head)
            idx, piece = rest.split("]", 1)
            parts.append(int(idx))
        if piece:
            parts.append(piece)
    return parts


def format_path(parts) -> str:
    """The inverse of :func:`split_path`: ``["a", 0, "b"]`` -> ``"a[0].b"``."""
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def parse_assignment(item, *, form="key.path=value", error=MapError):
    """Split one ``--set`` option into its key path and the text of its value.

    Parameters
    ----------
    item : str
        ``KEY.PATH=TEXT``.
    form : str
        How the option should look, for the message.
    error : type
        The exception raised on a malformed option.

    Returns
    -------
    key, text : str

    Examples
    --------
    >>> parse_assignment("controller.beta=2")
    ('controller.beta', '2')
    """
    item = str(item)
    if "=" not in item:
        raise error(f"--set {item}: expected {form}")
    key, text = item.split("=", 1)
    key = key.strip()
    if not key:
        raise error(f"--set {item}: empty key path")
    try:
        split_path(key)
    except ValueError:
        raise error(f"--set {item}: {key} is not a key path (use a.b[0].c)") from None
    return key, text


def parse_overrides(items) -> dict:
    """``["a.b=1", "c[0].d=x"]`` -> ``{"a.b": 1, "c[0].d": "x"}`` (values as :func:`parse_value`).

    Examples
    --------
    >>> parse_overrides(["controller.beta=2", "name=x y"])
    {'controller.beta': 2, 'name': 'x y'}
    """
    out = {}
    for item in items or []:
        key, text = parse_assignment(item)
        out[key] = parse_value(text, where=f"--set {key}")
    return out


def _show(node):
    if isinstance(node, list):
        return f"a list of {len(node)}"
    return "nothing (null)" if node is None else repr(node)


def apply_overrides(raw: dict, overrides, *, file="<map>") -> dict:
    """A copy of ``raw`` with key-path overrides applied (missing mappings are created).

    Parameters
    ----------
    raw : dict
        A map as read from YAML.
    overrides : dict or list of str
        ``{key path: value}``, or ``--set`` options (:func:`parse_overrides`).
    file : str
        The map's file, for messages.

    Examples
    --------
    >>> apply_overrides({"a": {"b": 1}}, {"a.b": 2, "c.d": 3})
    {'a': {'b': 2}, 'c': {'d': 3}}
    """
    if isinstance(overrides, (list, tuple)):
        overrides = parse_overrides(overrides)
    from .fileio import plain

    out = copy.deepcopy(raw)
    for key, value in overrides.items():
        value = plain(value)
        try:
            parts = split_path(key)
        except ValueError:
            raise MapError(f"{file}: {key}: not a key path (use a.b[0].c)") from None
        node = out
        for j, part in enumerate(parts):
            last = j == len(parts) - 1
            where = key if last else format_path(parts[: j + 1])
            if isinstance(part, int):
                if not isinstance(node, list) or part >= len(node) or part < 0:
                    raise MapError(f"{file}: {where}: no such list entry")
                if last:
                    node[part] = value
                else:
                    node = node[part]
            else:
                if not isinstance(node, dict):
                    raise MapError(f"{file}: {where}: cannot set a key inside {_show(node)}")
                if last:
                    node[part] = value
                else:
                    if node.get(part) is None:
                        node[part] = {}
                    node = node[part]
    return out

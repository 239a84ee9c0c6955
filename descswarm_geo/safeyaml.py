"""Bounded YAML loading: :class:`yaml.SafeLoader` with duplicate keys, size and depth refused.

Every YAML the package reads from a user (map files, ROS map YAML, ``--set``
values, sweep maps) goes through :func:`load`.  On top of what ``safe_load``
refuses (tags that would run code), it refuses

- a key given twice in one mapping (``safe_load`` silently keeps the last),
- nesting deeper than :data:`MAX_DEPTH` levels, counted through aliases
  (deep input would otherwise end in ``RecursionError``),
- a document that expands to more than :data:`MAX_NODES` nodes, counting
  every node each time an alias repeats it ("billion laughs": a few hundred
  bytes that expand to 10^9 values),
- an alias that contains itself (a recursive structure).

Those are :class:`~descswarm_geo.errors.MapError` messages
``<where>: <key.path>: <rule> (line N)``.  Malformed YAML is still raised as
:class:`yaml.YAMLError`, so each caller keeps its own wording for syntax errors.
The checks run on the composed node graph, before any Python object is built.
"""

from __future__ import annotations

import yaml

from .errors import MapError

__all__ = ["MAX_DEPTH", "MAX_NODES", "load"]

#: Most nesting levels (mappings and sequences) a document may have, through aliases.
MAX_DEPTH = 100
#: Most nodes (scalars, sequences, mappings) a document may expand to, aliases counted each time.
MAX_NODES = 1_000_000


def _format(parts):
    out = ""
    for index in parts:
        out = (
            f"{out}[{index}]"
            if isinstance(index, int)
            else (f"{out}.{index}" if out else str(index))
        )
    return out


class _BoundedLoader(yaml.SafeLoader):
    """SafeLoader that tracks the key path while composing and refuses duplicate keys and depth."""

    def __init__(self, stream, where):
        super().__init__(stream)
        self._where = where
        self._parts = []  # key path of the node being composed (formatted only for a message)

    def _fail(self, path, rule, mark):
        line = f" (line {mark.line + 1})" if mark is not None else ""
        if len(path) > 80:
            path = path[:60] + "..."
        shown = f"{path}: " if path else ""
        raise MapError(f"{self._where}: {shown}{rule}{line}")

    def compose_node(self, parent, index):
        parts = self._parts
        if index is None:  # the document itself (parent None) or a mapping key
            part = None if parent is None else "<key>"
        elif isinstance(index, yaml.ScalarNode):
            part = index.value
        else:
            part = index if isinstance(index, int) else "<key>"
        if part is not None:
            parts.append(part)
        try:
            if len(parts) > MAX_DEPTH:
                self._fail(
                    _format(parts),
                    f"nested deeper than {MAX_DEPTH} levels",
                    self.peek_event().start_mark,
                )
            return super().compose_node(parent, index)
        finally:
            if part is not None:
                parts.pop()

    def compose_mapping_node(self, anchor):
        node = super().compose_mapping_node(anchor)
        seen = set()
        for key, _ in node.value:
            if not isinstance(key, yaml.ScalarNode) or key.tag == "tag:yaml.org,2002:merge":
                continue
            ident = (key.tag, key.value)
            if ident in seen:
                self._fail(_format([*self._parts, key.value]), "duplicate key", key.start_mark)
            seen.add(ident)
        return node


def _children(node):
    if isinstance(node, yaml.SequenceNode):
        return node.value
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return ()


def _check_expansion(root, fail):
    """Size and height of the tree ``root`` expands to (iterative, memoised per node)."""
    size, height = {}, {}
    on_stack = set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            on_stack.discard(key)
            kids = _children(node)
            size[key] = 1 + sum(size[id(k)] for k in kids)
            height[key] = (
                0
                if isinstance(node, yaml.ScalarNode)
                else 1 + max((height[id(k)] for k in kids), default=0)
            )
            if size[key] > MAX_NODES:
                fail(
                    "",
                    f"expands to more than {MAX_NODES:,} nodes (through aliases)",
                    node.start_mark,
                )
            if height[key] > MAX_DEPTH:
                fail(
                    "", f"nested deeper than {MAX_DEPTH} levels (through aliases)", node.start_mark
                )
            continue
        if key in size:
            continue
        if key in on_stack:
            fail("", "an alias refers to itself (a recursive structure)", node.start_mark)
        on_stack.add(key)
        stack.append((node, True))
        stack.extend((k, False) for k in _children(node) if id(k) not in size)
    return size.get(id(root), 0)


def load(text, *, where="<yaml>"):
    """One YAML document as Python objects, within the limits above.

    Parameters
    ----------
    text : str or bytes
        The YAML text.
    where : str
        What the text is, at the start of every message (a file name, ``--set x``).

    Returns
    -------
    object
        What :func:`yaml.safe_load` returns (None for an empty document).

    Raises
    ------
    MapError
        A duplicate key, too deep, too large, or a recursive alias.
    yaml.YAMLError
        The text is not YAML (the caller words it).

    Examples
    --------
    >>> load("a: [1, 2]")
    {'a': [1, 2]}
    >>> load("a: 1\\nb: {c: 2, c: 3}\\n", where="m.yaml")
    Traceback (most recent call last):
    ...
    descswarm_geo.errors.MapError: m.yaml: b.c: duplicate key (line 2)
    """
    loader = _BoundedLoader(text, where)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_expansion(node, loader._fail)
        return loader.construct_document(node)
    finally:
        loader.dispose()

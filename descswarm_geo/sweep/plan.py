"""The run list of a sweep: the ``--set`` value grammar, seed lists, run ids and :func:`plan`.

A sweep is the Cartesian product of a few map keys, each over a list of
values, and of a list of seeds; every combination is one :class:`Run`, named
by a hash of what determines its result (:func:`run_id`).  See
``docs/cluster.md``.  Nothing here needs the optional sweep dependencies.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, MapError
from ..limits import MAX_RUNS, MAX_SEED
from ..overrides import parse_assignment, parse_value

__all__ = [
    "MAX_RUNS",
    "MAX_SEED",
    "Run",
    "describe",
    "parse_grid",
    "parse_seeds",
    "parse_values",
    "plan",
    "run_id",
]


# ------------------------------------------------------------------ parsing
def _split_top(text):
    """Split on commas outside brackets, braces and quotes."""
    parts, depth, quote, cur = [], 0, None, []
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return [p.strip() for p in parts]


_RANGE = re.compile(r"^([^:\[\]{}]+):([^:\[\]{}]+):([^:\[\]{}]+)$")


def _number(s):
    try:
        return int(s)
    except ValueError:
        return float(s)


def _tidy(x):
    """Round a linspace value to 12 significant digits (0.30000000000000004 -> 0.3)."""
    return float(f"{x:.12g}")


def parse_values(text, *, key="value"):
    """The values of one ``--set`` option: a list, ranges, or both.

    Parameters
    ----------
    text : str
        Comma-separated values, each parsed as YAML (``0.5,1,2``,
        ``clipped,quadratic``, ``[1, 2],[3, 4]``), or ranges ``LO:HI:N`` of N
        evenly spaced values from LO to HI inclusive.  Ranges of integers
        with an integer step give integers.
    key : str
        The key path, for error messages.

    Returns
    -------
    list
        The values in the order given.

    Raises
    ------
    ConfigError
        An empty value or a malformed range.

    Examples
    --------
    >>> parse_values("0.1:0.5:5")
    [0.1, 0.2, 0.3, 0.4, 0.5]
    >>> parse_values("1,2.5,clipped,[1, 2]")
    [1, 2.5, 'clipped', [1, 2]]
    >>> parse_values("0:10:3")
    [0, 5, 10]
    """
    out = []
    for piece in _split_top(str(text)):
        if not piece:
            raise ConfigError(f"--set {key}={text}: empty value (expected V1,V2,... or LO:HI:N)")
        m = _RANGE.match(piece)
        if m:
            try:
                lo, hi, n = (_number(g.strip()) for g in m.groups())
            except ValueError:
                m = None
        if m:
            if not isinstance(n, int) or n < 1:
                raise ConfigError(
                    f"--set {key}={text}: range {piece}: N must be an integer >= 1, "
                    f"got {m.group(3)}"
                )
            if n + len(out) > MAX_RUNS:
                raise ConfigError(
                    f"--set {key}={text}: range {piece}: N is more than the "
                    f"{MAX_RUNS:,} runs a sweep may have"
                )
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ConfigError(f"--set {key}={text}: range {piece}: LO and HI must be finite")
            if n == 1:
                out.append(lo)
            elif isinstance(lo, int) and isinstance(hi, int) and (hi - lo) % (n - 1) == 0:
                step = (hi - lo) // (n - 1)
                out.extend(lo + i * step for i in range(n))
            else:
                out.extend(_tidy(v) for v in np.linspace(float(lo), float(hi), n))
            continue
        out.append(parse_value(piece, where=f"--set {key}"))
    return out


def parse_grid(items) -> dict:
    """The swept keys and their values, from ``--set`` options or a mapping.

    Parameters
    ----------
    items : list of str or dict
        ``["controller.beta=0.5,1,2", "controller.collision.alpha=0.1:1:10"]``
        (see :func:`parse_values`), or ``{key path: values}`` where values is
        a list, an array, a range, a single value or a string in the
        ``--set`` syntax.

    Returns
    -------
    dict
        ``{key path: list of values}`` in the order given.

    Examples
    --------
    >>> parse_grid(["controller.beta=0.5,1", "sensing.detection=true"])
    {'controller.beta': [0.5, 1], 'sensing.detection': [True]}
    >>> parse_grid({"controller.beta": np.array([1.0, 2.0]), "task.type": "static"})
    {'controller.beta': [1.0, 2.0], 'task.type': ['static']}
    """
    grid = {}
    if items is None:
        return grid
    if isinstance(items, dict):
        for key, values in items.items():
            key = str(key).strip()
            if not key:
                raise ConfigError("grid: empty key path")
            if isinstance(values, str):
                values = parse_values(values, key=key)
            elif isinstance(values, (list, tuple, range, np.ndarray)):
                values = [v.item() if isinstance(v, np.generic) else v for v in values]
            else:
                values = [values.item() if isinstance(values, np.generic) else values]
            if not values:
                raise ConfigError(f"grid: {key}: no values")
            grid[key] = values
        return grid
    if isinstance(items, str):
        items = [items]
    for item in items:
        key, text = parse_assignment(
            item, form="KEY.PATH=V1,V2,... or KEY.PATH=LO:HI:N", error=ConfigError
        )
        if key in grid:
            raise ConfigError(f"--set {item}: {key} is set twice; give all its values in one --set")
        grid[key] = parse_values(text, key=key)
    return grid


def parse_seeds(seeds) -> list:
    """The seeds of a sweep.

    Parameters
    ----------
    seeds : str, int, iterable of int or None
        ``"0..99"`` (inclusive), ``"1,2,3"``, ``"0..9,20"``, one integer, an
        iterable of integers, or None for the map's own seeds.

    Returns
    -------
    list of int, or [None]
        Seeds >= 0, duplicates removed, order kept.

    Examples
    --------
    >>> parse_seeds("0..3")
    [0, 1, 2, 3]
    >>> parse_seeds("5,1..2")
    [5, 1, 2]
    >>> parse_seeds(None)
    [None]
    """
    if seeds is None or (isinstance(seeds, (list, tuple)) and list(seeds) == [None]):
        return [None]
    out = []
    if isinstance(seeds, str):
        for piece in _split_top(seeds):
            m = re.fullmatch(r"(-?\d+)\s*\.\.\s*(-?\d+)", piece)
            if m:
                a, b = int(m.group(1)), int(m.group(2))
                if b < a:
                    raise ConfigError(
                        f"--seeds {seeds}: range {piece} runs backwards (A..B needs A <= B)"
                    )
                if b - a + 1 + len(out) > MAX_RUNS:
                    raise ConfigError(
                        f"--seeds {seeds}: range {piece} has {b - a + 1:,} seeds, more "
                        f"than the {MAX_RUNS:,} runs a sweep may have"
                    )
                out.extend(range(a, b + 1))
            elif re.fullmatch(r"-?\d+", piece):
                out.append(int(piece))
            else:
                raise ConfigError(
                    f"--seeds {seeds}: expected A..B or a list 1,2,3 of integers, got {piece!r}"
                )
    elif isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        out = [int(seeds)]
    else:
        for s in seeds:
            if isinstance(s, bool) or not isinstance(s, (int, np.integer)):
                raise ConfigError(f"seeds: expected integers, got {s!r}")
            out.append(int(s))
    if not out:
        raise ConfigError(f"seeds: no seeds in {seeds!r}")
    bad = [s for s in out if not 0 <= s <= MAX_SEED]
    if bad:
        raise ConfigError(f"seeds: must be in [0, {MAX_SEED}], got {bad[0]}")
    return list(dict.fromkeys(out))


# -------------------------------------------------------------------- runs
def _canon(x):
    """Plain JSON types; integral floats become ints (1.0 and 1 are the same run)."""
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, np.generic):
        x = x.item()
        if isinstance(x, bool):
            return x
    if isinstance(x, int):
        return int(x)
    if isinstance(x, float):
        return int(x) if x.is_integer() and abs(x) < 2**53 else x
    if isinstance(x, dict):
        return {str(k): _canon(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_canon(v) for v in x]
    if isinstance(x, np.ndarray):
        return _canon(x.tolist())
    return str(x)


def _canonical_json(obj) -> str:
    return json.dumps(_canon(obj), sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def run_id(raw, seed=None, steps=None) -> str:
    """The id of a run: a hash of what determines its result.

    Parameters
    ----------
    raw : dict
        The map as read from YAML, overrides applied.
    seed : int or None
        The sweep seed.
    steps : int or None
        The ``steps`` asked of the sweep (None: the map's own).

    Returns
    -------
    str
        The first 16 hex digits of the SHA-256 of the canonical JSON (sorted
        keys, no spaces, integral floats as ints) of
        ``{"map": raw, "seed": seed, "steps": steps}``.

    Examples
    --------
    >>> a = run_id({"controller": {"beta": 1}}, seed=3)
    >>> b = run_id({"controller": {"beta": 1.0}}, seed=3)
    >>> c = run_id({"controller": {"beta": 1}}, seed=4)
    >>> a == b, a == c
    (True, False)
    >>> len(a)
    16
    """
    text = _canonical_json({"map": raw, "seed": seed, "steps": steps})
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


@dataclass(frozen=True, eq=False)
class Run:
    """One run of a sweep.

    Attributes
    ----------
    id : str
        See :func:`run_id`.
    map : str
        Absolute path of the map file (workers must see the same path).
    overrides : dict
        ``{key path: value}`` applied by :func:`~descswarm_geo.mapfile.load_map`
        (``simulation.steps`` included when the sweep sets ``steps``).
    seed : int or None
    steps : int or None
    columns : dict
        ``{key path: value}`` as stored in the results table (lists and
        mappings, or keys whose values mix types, as JSON strings).
    """

    id: str
    map: str
    overrides: dict
    seed: int | None
    steps: int | None
    columns: dict = field(default_factory=dict)


def _column_kind(v):
    if v is None:
        return None
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, (int, float)):
        return "number"
    if isinstance(v, str):
        return "str"
    return "json"


def _column_values(values):
    """How a key's values are stored: as they are, or all as JSON text if their types mix."""
    kinds = {_column_kind(v) for v in values} - {None}
    if len(kinds) <= 1 and "json" not in kinds:
        return list(values)
    return [None if v is None else json.dumps(_canon(v), sort_keys=True) for v in values]


def plan(map_path, grid=None, seeds=None, *, steps=None) -> list:
    """The run list of a sweep: the Cartesian product of the grid and the seeds.

    Parameters
    ----------
    map_path : str or Path
        The YAML map.
    grid : dict or list of str, optional
        See :func:`parse_grid`.
    seeds : optional
        See :func:`parse_seeds`.
    steps : int, optional
        Overrides ``simulation.steps`` of every run.

    Returns
    -------
    list of Run
        In product order (the last key varies fastest, then the seed), runs
        with equal ids kept once.

    Raises
    ------
    MapError
        The map file cannot be read as YAML.
    ConfigError
        A malformed grid or seed list.
    """
    path = Path(map_path).resolve()
    from ..mapfile import read_raw

    raw = read_raw(path)
    grid = parse_grid(grid)
    seed_list = parse_seeds(seeds)
    if steps is not None:
        if isinstance(steps, bool) or int(steps) != steps or steps < 0:
            raise ConfigError(f"steps: must be an integer >= 0, got {steps!r}")
        steps = int(steps)
        if "simulation.steps" in grid:
            raise ConfigError("steps: given and also swept as simulation.steps; use one of them")
    n_runs = len(seed_list) * math.prod(len(v) for v in grid.values())
    if n_runs > MAX_RUNS:
        raise ConfigError(
            f"sweep: {n_runs:,} runs (values x seeds), more than the limit of "
            f"{MAX_RUNS:,}; split it into several sweeps"
        )
    keys = list(grid)
    shown = {k: dict(zip(map(_canonical_json, grid[k]), _column_values(grid[k]))) for k in keys}
    runs, seen = [], set()
    for combo in itertools.product(*(grid[k] for k in keys)):
        overrides = dict(zip(keys, combo))
        if steps is not None:
            overrides["simulation.steps"] = steps
        try:
            from ..mapfile import apply_overrides

            resolved = {"map": apply_overrides(raw, overrides, file=str(path))}
        except MapError:  # the worker reports it; hash what was asked
            resolved = {"map": raw, "overrides": overrides}
        columns = {k: shown[k][_canonical_json(v)] for k, v in zip(keys, combo)}
        for seed in seed_list:
            rid = run_id(resolved, seed, steps)
            if rid in seen:
                continue
            seen.add(rid)
            runs.append(Run(rid, str(path), overrides, seed, steps, columns))
    return runs


def describe(grid, seeds, n_runs) -> str:
    """The size of a run list, as printed before a sweep starts.

    Examples
    --------
    >>> describe({"controller.beta": [0.5, 1, 2]}, [0, 1], 6)
    'controller.beta (3) x seeds (2) = 6 runs'
    """
    parts = [f"{k} ({len(v)})" for k, v in grid.items()]
    if seeds != [None]:
        parts.append(f"seeds ({len(seeds)})")
    total = math.prod(len(v) for v in grid.values()) * len(seeds)
    text = " x ".join(parts) if parts else "the map as it is"
    text += f" = {total} run{'s' if total != 1 else ''}"
    if n_runs != total:
        text += f" ({total - n_runs} identical to another, kept once)"
    return text

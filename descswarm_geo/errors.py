"""Exception hierarchy of descswarm_geo.

Every error the package raises on purpose derives from :class:`DescswarmError`
and from the builtin that matches its meaning, so ``except ValueError`` keeps
working for callers who do not know this package.
"""

__all__ = [
    "ConfigError",
    "DependencyError",
    "DescswarmError",
    "DivergenceError",
    "GainWarning",
    "GeometryError",
    "GeometryWarning",
    "MapError",
    "OutputError",
    "ParameterWarning",
    "ResourceError",
    "SizeWarning",
    "WriteError",
]


class DescswarmError(Exception):
    """Base class of every error raised on purpose by descswarm_geo."""


class GeometryError(DescswarmError, ValueError):
    """An obstacle's geometry is invalid or unusable for the operation asked."""


class ConfigError(DescswarmError, ValueError):
    """A parameter breaks a rule of the method (e.g. ``0 <= r < R``)."""


class MapError(DescswarmError, ValueError):
    """A map file (or a file it refers to) is malformed.

    The message starts with the file and the key path, e.g.
    ``maps/x.yaml: agents[3].descriptor.sigma: must be > 0, got -1``.
    """


class OutputError(DescswarmError, OSError):
    """An output path cannot be used: a file where a directory is needed, not writable,
    a device node, a FIFO, a reused run directory without ``overwrite`` (CLI exit 2)."""


class WriteError(OutputError):
    """Writing an output failed part-way: disk full, quota, I/O error (CLI exit 1).

    Only whole files are left: the temporary file is removed and the target,
    if it existed, keeps its earlier complete content.
    """


class DependencyError(DescswarmError, ImportError):
    """An optional dependency is missing; the message names the extra that installs it."""


class ResourceError(DescswarmError, MemoryError):
    """A request would need more memory than the machine has."""


class SizeWarning(UserWarning):
    """A mission that fits in memory but whose work per step is very large (``budget``)."""


class DivergenceError(DescswarmError, ArithmeticError):
    """A run's next step would leave finite arithmetic (an overflow, NaN, or a position beyond
    ``limits.MAX_REACH``); the run stops before it.  ``result``, when set, holds what was
    simulated."""

    result = None


class GainWarning(UserWarning):
    """The controller gains fall outside what the stability argument covers."""


class ParameterWarning(UserWarning):
    """Parameters that run, but defeat part of the method (see ``docs/theory.md``)."""


class GeometryWarning(UserWarning):
    """Input geometry was changed to make it usable (e.g. an invalid polygon repaired)."""

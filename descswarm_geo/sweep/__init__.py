"""Sweeps (being split by topic)."""

from .plan import *  # noqa: F401,F403
from .plan import __all__  # noqa: F401

"""Sensors (being split by topic)."""

from .base import *  # noqa: F401,F403
from .base import __all__  # noqa: F401

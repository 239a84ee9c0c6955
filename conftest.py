"""Root test configuration: docstring examples of the package run with the tests
(``--doctest-modules`` over ``descswarm_geo/``, see pyproject.toml), on matplotlib's Agg backend."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

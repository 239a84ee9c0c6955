"""The numeric domains of the map format: ranges inside which the maths stays finite.

One declaration, used by the map spec (:mod:`descswarm_geo.spec`), the raster
readers (:mod:`descswarm_geo.formats`) and the command line.  The ranges are
physically generous: a length of 1e-9 map units is a nanometre on a metre map,
1e9 is six times the Earth-Sun distance in kilometres.  ``docs/map-format.md``
lists which key has which range.
"""

__all__ = [
           "MAX_COORD",
           "MAX_COUNT",
           "MAX_GAIN",
           "MAX_LENGTH",
           "MAX_REACH",
    "MAX_RUNS",
           "MAX_SEED",
           "MAX_STEPS",
           "MAX_TIME",
           "MIN_GAIN",
           "MIN_LENGTH",
           "MIN_TIME",
]

#: Positive lengths (sigma, ranges, radii, distances, resolution, cell size, speeds) lie in
#: [MIN_LENGTH, MAX_LENGTH] map units (per unit time for speeds).
MIN_LENGTH = 1e-9
MAX_LENGTH = 1e9
#: Coordinates (points, bounds, origins, translations) lie in [-MAX_COORD, MAX_COORD].
MAX_COORD = 1e9
#: Gains, peaks, steepnesses, barrier values M, demand values, importance lie in
#: [MIN_GAIN, MAX_GAIN] (or [0, MAX_GAIN] where 0 is allowed).
MIN_GAIN = 1e-12
MAX_GAIN = 1e12
#: The time step dt lies in [MIN_TIME, MAX_TIME].
MIN_TIME = 1e-9
MAX_TIME = 1e9
#: A run stops (DivergenceError) before a step that would put an agent beyond this distance
#: from the origin: 1000 times the largest coordinate a map may give.
MAX_REACH = 1e12
#: Most steps of a run, and most agents or patience steps (counts).
MAX_STEPS = 10**9
MAX_COUNT = 10**9
#: Largest seed (seeds are stored as int64).
MAX_SEED = 2**63 - 1
#: Most runs one sweep may plan (grid values x seeds); a larger study is several sweeps.
MAX_RUNS = 1_000_000

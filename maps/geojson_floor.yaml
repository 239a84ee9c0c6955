# A GeoJSON floor plan (WRLD Westport House, floor 1), read through `geojson:`.
# The file is in lon/lat (CRS84); the loader projects it to metres on a local
# tangent plane about the plan's centre.  Every wall, window, stair and lift
# polygon is an obstacle; the building outline (the whole footprint) and the
# doors (openings) are left out with `exclude`.  Six agents start in the
# open hall among its pillars and cover it (effective coverage).
# The barrier cap M = 5 stays below the clipped weight's floor (10), so u_obs does not
# switch itself off near walls (docs/theory.md, Finding 2).
version: 1
name: geojson-westport-floor-1
domain:
  bounds: [[-30, -32], [30, 32]]
  resolution: 0.5
obstacles:
  - geojson: data/floorplans/wrld-indoor-maps-api/examples/westport-house/westport-house-floor-1.geojson
    exclude: {type: [building_outline, door]}
    name: floor1
task:
  type: effective
  demand: 1.0
agents:
  - random: {count: 6, region: {box: {min: [-10, -10], max: [10, 10]}}, seed: 1}
    descriptor: {type: sigmoid, peak: 1.0, range: 2.5, steepness: 2.0}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  obstacle: {r: 0.3, R: 1.5, M: 5.0}
  # D and d beyond the domain's diagonal: only the repulsive band (r, R) of eq. 20 acts
  collision: {omega: 1.0, r: 0.6, R: 1.5, D: 100.0, d: 120.0, M: 100.0}
simulation:
  dt: 0.02
  steps: 500

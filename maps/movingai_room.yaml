# A MovingAI benchmark map (room-64-64-8: 64 x 64 cells of 8 x 8 rooms with
# one-cell doors), read through `movingai:` with 1 m cells; every connected
# blocked region becomes one polygon obstacle.  The domain is the map's
# top-left quarter (16 rooms) on a 0.5 m grid; six agents are placed at
# random in free space (seeded) and do effective coverage of their rooms.
# The barrier cap M = 5 stays below the clipped weight's floor (10), so u_obs does not
# switch itself off near walls (docs/theory.md, Finding 2).
version: 1
name: movingai-room
domain:
  bounds: [[0, 32], [32, 64]]
  resolution: 0.5
obstacles:
  - movingai: data/movingai/pibt2/map/room-64-64-8.map
    cell_size: 1.0
    name: rooms
task:
  type: effective
  demand: 1.0
agents:
  - random: {count: 6, region: {box: {min: [1, 33], max: [31, 63]}}, seed: 3}
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 3.0}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  obstacle: {r: 0.2, R: 1.0, M: 5.0}
  # D and d beyond the domain's diagonal: only the repulsive band (r, R) of eq. 20 acts
  collision: {omega: 1.0, r: 0.4, R: 1.0, D: 60.0, d: 70.0, M: 100.0}
simulation:
  dt: 0.02
  steps: 500

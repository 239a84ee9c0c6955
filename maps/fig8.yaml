# Fig. 8: static coverage with collision avoidance (eqs. 19-21).
#
# Four identical Gaussian agents on the corners of a square around a small,
# strong demand spot (value 5 > what the four peaks of 1 can give).  The
# positive part of the error only rewards covering the spot, so without the
# collision term all four run into its centre and meet there (pair distance
# 0).  With it, the repulsive band (r, R) of eq. 20 stops them on a smaller
# square, every pair at least r apart.
# Checked by examples/fig8_collision_avoidance.py.
version: 1
name: fig8-collision-avoidance
domain:
  bounds: [[0, 0], [10, 10]]
  resolution: 0.2
task:
  type: static
  demand:
    - circle: {center: [5, 5], radius: 1.0}
      value: 5.0
agents:
  - position: [3, 3]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.0}
  - position: [7, 3]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.0}
  - position: [7, 7]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.0}
  - position: [3, 7]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.0}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  collision: {omega: 1.0, r: 0.5, R: 1.5, D: 6.0, d: 9.0, M: 100.0}
simulation:
  dt: 0.01
  steps: 400

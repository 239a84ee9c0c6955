# Fig. 9: effective coverage with collision avoidance.
#
# Four Gaussian agents start as a 2 m square in a corner of a 20 m x 20 m
# field.  Without the collision term each runs off to its own uncovered
# ground and the swarm spreads over the field.  With it, the attractive band
# (D, d) of eq. 20 holds every pair within d while the swarm sweeps the field
# as a group, and the repulsive band keeps them at least r apart.
# Checked by examples/fig9_effective_collision.py.
version: 1
name: fig9-effective-collision-avoidance
domain:
  bounds: [[0, 0], [20, 20]]
  resolution: 0.25
task:
  type: effective
  demand: 1.0
agents:
  - position: [2, 2]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.0}
  - position: [4, 2]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.0}
  - position: [4, 4]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.0}
  - position: [2, 4]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.0}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  collision: {omega: 1.0, r: 0.5, R: 1.5, D: 4.0, d: 7.0, M: 100.0}
simulation:
  dt: 0.04
  steps: 500

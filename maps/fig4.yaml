# Fig. 4: effective coverage (eq. 7) among obstacles.
#
# Four sigmoid agents start on the left edge of a 20 m x 10 m hall with a
# pillar, a rock and a crate.  d* = max(0, 1 - Z) shrinks where they have
# been, so they keep moving to uncovered ground; J = J_df never increases
# along the run (Lyapunov argument of Section III: the task part dJ/dt|_Z <= 0
# and the motion part -beta |grad J|^2 <= 0) but it levels off well above
# zero: agents stall once no uncovered demand is within reach, and the
# ground behind the pillar stays mostly uncovered (the two middle agents stall
# in front of it).
# Checked by examples/fig4_effective_coverage.py.
version: 1
name: fig4-effective-coverage
domain:
  bounds: [[0, 0], [20, 10]]
  resolution: 0.2
obstacles:
  - polygon: [[6, 2], [8, 2], [8, 6], [7, 7], [6, 6]]
    name: pillar
  - circle: {center: [13, 6.5], radius: 1.2}
    name: rock
  - box: {min: [15, 1], max: [17, 3]}
    name: crate
task:
  type: effective
  demand: 1.0
agents:
  - position: [1.5, 2]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.0, steepness: 4.0}
  - position: [1.5, 4]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.0, steepness: 4.0}
  - position: [1.5, 6]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.0, steepness: 4.0}
  - position: [1.5, 8]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.0, steepness: 4.0}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  obstacle: {r: 0.2, R: 1.5, M: 5.0}
simulation:
  dt: 0.04
  steps: 1200

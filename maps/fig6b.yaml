# Fig. 6(b): obstacle detection under dynamic (persistent) coverage.
#
# The field, the obstacles, the agents, the controller and the sensor of
# fig6a.yaml; only the task differs: Z' = D - lambda Z with decay
# lambda = 0.2 /s, d* = max(0, 1 - Z).  Covered ground regains demand within
# a few 1/lambda = 5 s, so there is always uncovered demand near every agent
# and the agents never stop (fig6a's agents stall before half the run): they
# keep passing new stretches of the obstacles, and detection keeps growing
# to well above fig6a's.  The decay must be slow: with lambda = 2, Z settles
# at D / lambda <= 0.5 < 1 under a hovering agent, demand stays high
# everywhere, and the agents wander jerkily over the lower half of the field
# instead of travelling (detection about 0.14).
# As in fig6a, the 1.5 m sensing disk is wider than r plus the longest
# (guard-capped) step, so no agent comes within r of any obstacle.
# Checked by examples/fig6_detection.py.
version: 1
name: fig6b-detection-dynamic
domain:
  bounds: [[0, 0], [20, 20]]
  resolution: 0.2
obstacles:
  - polygon: [[4, 6], [9, 6], [9, 7], [5, 7], [5, 10], [4, 10]]
    name: corner-wall
  - circle: {center: [12.5, 4.5], radius: 1.2}
    name: pillar
  - box: {min: [15, 9], max: [17.5, 11]}
    name: crate
  - polygon: [[8, 12], [11, 11.5], [12, 14], [9.5, 15.5], [7.5, 14]]
    name: rock
  - polygon: [[3, 15], [6, 15], [4.5, 18]]
    name: wedge
  - polygon: [[14, 15], [18, 15], [18, 18], [16.5, 16.5], [14, 18]]
    name: notch
task:
  type: dynamic
  demand: 1.0
  decay: 0.2
agents:
  - position: [1.0, 1.0]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
  - position: [2.5, 1.0]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
  - position: [1.0, 2.5]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
  - position: [2.5, 2.5]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
  - position: [4.0, 1.0]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
  - position: [1.0, 4.0]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  # R = 1 m < the 1.5 m sensing range: an obstacle is seen before it can act
  obstacle: {r: 0.2, R: 1.0, M: 5.0}
  # D and d beyond the field's diagonal: only the repulsive band (r, R) of eq. 20 acts
  collision: {omega: 1.0, r: 0.4, R: 1.0, D: 30.0, d: 40.0, M: 100.0}
sensing:
  detection: true
  threshold: 0.5
  occlusion: false
simulation:
  dt: 0.05
  steps: 2000

# Fig. 6(a): obstacle detection under effective coverage (eq. 7).
#
# Six sigmoid agents start in the bottom-left corner of a 20 m x 20 m field
# with six obstacles (a corner wall, a pillar, a crate, a rock, a wedge and a
# notched block), all unknown at the start.  Each agent senses the
# super-level set {d_i >= tau = 0.5} of its descriptor, a disk of radius
# range = 1.5 m; what of an obstacle falls in a disk becomes known, and only
# the known parts act on the controller (u_obs, d_obs, d* = 0 on known
# cells).  Under effective coverage d* = max(0, 1 - Z) only falls: the agents
# sweep outwards along the edge of the covered ground and stall once no
# uncovered demand is within reach of their descriptors, so detection stops
# growing at about a third of the obstacle area.
# Same field and agents as fig6b.yaml (dynamic coverage), which detects more.
# The guard caps every step at r = 0.2 m and the sensing disk (1.5 m) is wider
# than r + r with no occlusion: every point within r of the next state is
# known at the current one, so no agent comes within r of any obstacle,
# known or not (docs/sensing.md, "Safety").
# Checked by examples/fig6_detection.py.
version: 1
name: fig6a-detection-effective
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
  type: effective
  demand: 1.0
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

# Fig. 6(a) with unicycle agents: maps/fig6a.yaml (same field, obstacles, sensing,
# effective task, gains and steps), every agent a unicycle starting with heading 0
# (+x): forward speed |v| <= 1 m/s, turn rate |omega| <= 2 rad/s, look-ahead
# l = 0.3 m (docs/theory.md, "Robot kinematics").  examples/unicycle_compare.py runs
# it beside fig6a.yaml and prints what changes (path length, coverage, detection
# time) and the checks: no sideways motion, the limits, no collision, J decreasing.
version: 1
name: fig6a-unicycle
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
    kinematics: {unicycle: {v_max: 1.0, omega_max: 2.0, lookahead: 0.3}}
  - position: [2.5, 1.0]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
    kinematics: {unicycle: {v_max: 1.0, omega_max: 2.0, lookahead: 0.3}}
  - position: [1.0, 2.5]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
    kinematics: {unicycle: {v_max: 1.0, omega_max: 2.0, lookahead: 0.3}}
  - position: [2.5, 2.5]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
    kinematics: {unicycle: {v_max: 1.0, omega_max: 2.0, lookahead: 0.3}}
  - position: [4.0, 1.0]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
    kinematics: {unicycle: {v_max: 1.0, omega_max: 2.0, lookahead: 0.3}}
  - position: [1.0, 4.0]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
    kinematics: {unicycle: {v_max: 1.0, omega_max: 2.0, lookahead: 0.3}}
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

# Fig. 3 with unicycle agents: maps/fig3.yaml (same wall, demand, agents, gains and
# steps), every agent a unicycle that cannot move sideways: forward speed |v| <= 2 m/s,
# turn rate |omega| <= 3 rad/s, look-ahead point l = 0.4 m ahead of the agent
# (docs/theory.md, "Robot kinematics").  Agent 0's field of view is its body's
# heading.  examples/unicycle_compare.py runs it beside fig3.yaml and prints what
# changes (path length, time to cover, J) and the checks: no sideways motion, the
# limits, no collision, J decreasing.
version: 1
name: fig3-unicycle
domain:
  bounds: [[0, 0], [20, 10]]
  resolution: 0.2
obstacles:
  - box: {min: [7.0, 3.0], max: [7.4, 7.0]}
    name: wall
task:
  type: static
  demand:
    - box: {min: [8, 0], max: [20, 10]}
      value: 1.0
agents:
  - position: [4.5, 5.3]
    heading_deg: 0
    descriptor: {type: sigmoid_fov, peak: 1.0, range: 4.0, steepness: 2.0, fov_deg: 90,
                 angular_steepness: 6.0}
    kinematics: {unicycle: {v_max: 2.0, omega_max: 3.0, lookahead: 0.4}}
  - position: [4, 8.5]
    descriptor: {type: gaussian, peak: 1.0, sigma: 2.0}
    kinematics: {unicycle: {v_max: 2.0, omega_max: 3.0, lookahead: 0.4}}
  - position: [4, 1.5]
    descriptor: {type: gaussian, peak: 1.0, sigma: 2.0}
    kinematics: {unicycle: {v_max: 2.0, omega_max: 3.0, lookahead: 0.4}}
  - position: [2, 5]
    descriptor: {type: gaussian, peak: 1.0, sigma: 2.0}
    kinematics: {unicycle: {v_max: 2.0, omega_max: 3.0, lookahead: 0.4}}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  obstacle: {r: 0.2, R: 2.0, M: 5.0}
simulation:
  dt: 0.025
  steps: 800
  guard: true

# Fig. 3: static coverage past an obstacle, with and without the obstacle term u_obs.
#
# Three omnidirectional agents (Gaussian) and one with a 90-degree field of view
# (sigmoid_fov, agent 0, facing +x) start on the left; all the demand lies on
# the right, behind a thin wall.  Agent 0 sits on the wall's line of sight, so
# the demand pulls it straight at the wall.  Without u_obs only the clipped
# weight's penalty on covering the wall cells (d* = 0 there) resists, and
# that is too weak for a 0.4 m wall: agent 0 crosses it.  With u_obs (eq. 9,
# r = 0.2, R = 2) it turns and passes over the wall's top end instead.
# Checked by examples/fig3_obstacle_avoidance.py.
version: 1
name: fig3-obstacle-avoidance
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
  - position: [4, 8.5]
    descriptor: {type: gaussian, peak: 1.0, sigma: 2.0}
  - position: [4, 1.5]
    descriptor: {type: gaussian, peak: 1.0, sigma: 2.0}
  - position: [2, 5]
    descriptor: {type: gaussian, peak: 1.0, sigma: 2.0}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  obstacle: {r: 0.2, R: 2.0, M: 5.0}
simulation:
  dt: 0.025
  steps: 800
  guard: true

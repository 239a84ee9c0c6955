# Fig. 5: a symmetric deadlock.
#
# One agent, a wall and the demand behind it, all on the line y = 5, which is
# a mirror axis of the whole map (the grid is symmetric about it too).  The
# demand pulls the agent straight at the wall (u_task along +x, its y part is
# zero up to rounding); once the agent is within the influence distance R the
# obstacle term pushes straight back, the two cancel and the agent stops at
# about 1.9 m from the wall with the demand uncovered: J stays near its
# initial value and the run reports a deadlock (all agents still while J is
# above the threshold).  Checked by examples/fig5_deadlock.py.
version: 1
name: fig5-symmetric-deadlock
domain:
  bounds: [[0, 0], [20, 10]]
  resolution: 0.2
obstacles:
  - box: {min: [9, 2.5], max: [9.6, 7.5]}
    name: wall
task:
  type: static
  demand:
    - box: {min: [10, 3], max: [16, 7]}
      value: 1.0
agents:
  - position: [6, 5]
    descriptor: {type: sigmoid, peak: 1.0, range: 3.0, steepness: 2.0}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  obstacle: {r: 0.2, R: 2.0, M: 5.0}
simulation:
  dt: 0.025
  steps: 400
  stop_when: {patience: 20}

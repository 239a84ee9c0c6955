# Moving obstacles: six agents cover a 24 m x 12 m room (static coverage, uniform demand) while
# a 2 m x 2 m box (a cart) crosses it along the middle, there and back; two agents start on
# its path.
#
# The box moves by a pose law (motion: waypoints, 0.8 m/s, looping); the agents' top speed is
# 1.5 m/s, faster than the cart, so every contact is avoidable: the safety guard keeps every
# recorded state r = 0.3 m clear of the cart at that time, swept over each step.  The cart's
# footprint is Q_obs(t): d* = 0 under it, so the task becomes time-varying and J is no longer
# monotone (docs/theory.md, "Moving obstacles").  A pillar stays where it is.
# Checked by examples/moving_obstacles.py.
version: 1
name: corridor-crossing
domain:
  bounds: [[0, 0], [24, 12]]
  resolution: 0.25
obstacles:
  - box: {min: [1, 5], max: [3, 7]}
    name: cart
    motion: {waypoints: [[2, 6], [22, 6]], speed: 0.8, loop: true}
  - circle: {center: [12, 10], radius: 0.8}
    name: pillar
task:
  type: static
  demand: 1.0
agents:
  - position: [6, 3]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.5}
  - position: [10, 6.5]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.5}
  - position: [18, 3]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.5}
  - position: [6, 9]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.5}
  - position: [16, 5.5]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.5}
  - position: [20, 9.5]
    descriptor: {type: gaussian, peak: 1.0, sigma: 1.5}
controller:
  obstacle: {r: 0.3, R: 2.0}
simulation:
  dt: 0.05
  steps: 600
  max_speed: 1.5

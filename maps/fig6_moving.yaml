# Fig. 6-style detection with moving obstacles: the field, agents, controller and sensor of
# fig6b.yaml (dynamic coverage, obstacles unknown at the start), with two of its obstacles
# moving: the crate drives at the agents' corner (keyframes, turning 1.2 rad on the way, then
# parked), the pillar circles the field's right half (waypoints, looping).
#
# A moving obstacle is detected as a static one (the sensed super-level sets {d_i >= tau}); its
# known part sits at its true pose while some agent senses part of it and at the pose where it
# was last seen otherwise (docs/moving-obstacles.md).  The agents' top speed (1 m/s) is above
# the obstacles' (crate 0.6 m/s, pillar 0.3 m/s): every contact is avoidable, and the guard
# keeps every recorded state r clear of the true obstacles at their pose at that time.
# Checked by examples/moving_obstacles.py.
version: 1
name: fig6-moving-detection
domain:
  bounds: [[0, 0], [20, 20]]
  resolution: 0.2
obstacles:
  - polygon: [[4, 6], [9, 6], [9, 7], [5, 7], [5, 10], [4, 10]]
    name: corner-wall
  - circle: {center: [12.5, 4.5], radius: 1.2}
    name: pillar
    # a robot: up and down the field's right half, 0.3 m/s, round and round
    motion: {waypoints: [[12.5, 4.5], [12.5, 13], [18.5, 13], [18.5, 4.5]], speed: 0.3,
             loop: true}
  - box: {min: [15, 9], max: [17.5, 11]}
    name: crate
    # a forklift: drives at the agents' corner, turning, then parks (keyframes, held after)
    motion: {keyframes: [[0, 16.25, 10, 0], [18, 8, 3, 1.2], [60, 8, 3, 1.2]]}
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
  steps: 1200
  max_speed: 1.0

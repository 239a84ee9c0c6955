# A ROS map_server map (AWS RoboMaker small house, 25 m x 25 m at 0.05 m/pixel), read
# through `occupancy:`; every connected occupied region becomes one polygon obstacle.
# The coverage grid is coarsened to 0.15 m and cropped to the house so a run is quick.
# The barrier cap M is 5, below the clipped weight's floor (10): with M above the
# floor, u_obs switches itself off once h exceeds the floor (docs/theory.md,
# Finding 2) and only the guard stops an agent at r; and since the house's outer
# wall is one connected region, hence one obstacle whose h (eq. 8) is spread over
# the whole wall, a large M also makes the term stiff for dt = 0.02.
# Five agents in the rooms do effective coverage of the house.  domain.area is left at its
# default, free: the map's unknown cells (outside the walls and inside furniture, 35 % of the
# grid) get d* = 0 and do not count in coverage_fraction.
version: 1
name: ros-small-house
domain:
  bounds: [[-10, -6.5], [10, 6.5]]
  resolution: 0.15
obstacles:
  - occupancy: data/ros/aws-robomaker-small-house-world/maps/turtlebot3_waffle_pi/map.yaml
    name: house
task:
  type: effective
  demand:
    - box: {min: [-9.3, -5.6], max: [9.4, 5.4]}
      value: 1.0
agents:
  - position: [-5.0, -3.5]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.0, steepness: 4.0}
  - position: [-4.0, -1.0]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.0, steepness: 4.0}
  - position: [1.5, 2.5]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.0, steepness: 4.0}
  - position: [6.5, -1.5]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.0, steepness: 4.0}
  - position: [1.0, 4.0]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.0, steepness: 4.0}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  obstacle: {r: 0.15, R: 0.8, M: 5.0}
  # D and d beyond the domain's diagonal: only the repulsive band (r, R) of eq. 20 acts
  collision: {omega: 1.0, r: 0.3, R: 0.8, D: 30.0, d: 40.0, M: 100.0}
simulation:
  dt: 0.02
  steps: 500

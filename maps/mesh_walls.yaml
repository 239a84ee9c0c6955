# A walls-only room (examples/walls_room.py): the floor and four walls of a
# 6 m x 5 m x 2.5 m room with no ceiling, and a zero-thickness partition wall
# from the middle of one long side (generated/walls_room.obj, written by
# walls_room_mesh() in the example).  The mesh is open, so it is read as a
# surface (`solid: false`): unsigned distances, no inside, no obstacle cells.
# Five agents start inside, on both sides of the partition, and do effective
# coverage of the whole domain (also outside the room and above it).  The
# obstacle term sums over obstacle cells (eq. 10), of which a surface has none:
# the safety guard alone keeps the agents r = 0.2 m from the walls.
version: 1
name: mesh-walls
domain:
  bounds: [[-1, -1, -0.5], [7, 6, 3.5]]
  resolution: 0.4
obstacles:
  - mesh: generated/walls_room.obj
    solid: false
    name: room
task:
  type: effective
  demand: 1.0
agents:
  - position: [1.0, 1.0, 1.0]
    descriptor: {type: gaussian, peak: 1.0, sigma: 0.6}
  - position: [1.0, 4.0, 1.2]
    descriptor: {type: gaussian, peak: 1.0, sigma: 0.6}
  - position: [2.6, 1.5, 0.8]
    descriptor: {type: gaussian, peak: 1.0, sigma: 0.6}
  - position: [4.5, 1.0, 1.0]
    descriptor: {type: gaussian, peak: 1.0, sigma: 0.6}
  - position: [4.5, 4.0, 1.5]
    descriptor: {type: gaussian, peak: 1.0, sigma: 0.6}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  obstacle: {r: 0.2, R: 1.0, M: 5.0}
  # D and d beyond the domain's diagonal: only the repulsive band (r, R) of eq. 20 acts
  collision: {omega: 1.0, r: 0.4, R: 1.0, D: 20.0, d: 30.0, M: 100.0}
simulation:
  dt: 0.02
  steps: 400

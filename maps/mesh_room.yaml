# A 3-D room (10 m x 8 m x 4 m; the domain box is the room) with a mesh
# obstacle read through `mesh:` (trimesh's torus.STL, a watertight ring lying
# flat, scaled 1.2x and lifted to the middle of the room), a cabinet from
# trimesh's box.obj (a 2 m cube scaled to 1.2 m), a spherical lamp and a
# box table.  Five agents with spherical (Gaussian) footprints start near
# the floor at one end and do effective coverage of the room.
# The barrier cap M = 5 stays below the clipped weight's floor (10), so u_obs does not
# switch itself off near walls (docs/theory.md, Finding 2).
version: 1
name: mesh-room
domain:
  bounds: [[0, 0, 0], [10, 8, 4]]
  resolution: 0.4
obstacles:
  - mesh: data/meshes/trimesh/models/torus.STL
    scale: 1.2
    translate: [5.0, 4.0, 2.0]
    name: ring
  - mesh: data/meshes/trimesh/models/box.obj
    scale: 0.6
    translate: [8.5, 1.5, 0.6]
    name: cabinet
  - sphere: {center: [2.5, 6.0, 3.0], radius: 0.7}
    name: lamp
  - box: {min: [6.5, 5.5, 0.0], max: [8.5, 7.0, 0.8]}
    name: table
task:
  type: effective
  demand: 1.0
agents:
  - position: [1.0, 1.0, 1.0]
    descriptor: {type: gaussian, peak: 1.0, sigma: 0.8}
  - position: [1.0, 3.0, 1.0]
    descriptor: {type: gaussian, peak: 1.0, sigma: 0.8}
  - position: [1.0, 5.0, 1.0]
    descriptor: {type: gaussian, peak: 1.0, sigma: 0.8}
  - position: [1.0, 7.0, 1.0]
    descriptor: {type: gaussian, peak: 1.0, sigma: 0.8}
  - position: [1.5, 4.0, 2.5]
    descriptor: {type: gaussian, peak: 1.0, sigma: 0.8}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  obstacle: {r: 0.2, R: 1.0, M: 5.0}
  # D and d beyond the domain's diagonal: only the repulsive band (r, R) of eq. 20 acts
  collision: {omega: 1.0, r: 0.4, R: 1.0, D: 20.0, d: 30.0, M: 100.0}
simulation:
  dt: 0.02
  steps: 400

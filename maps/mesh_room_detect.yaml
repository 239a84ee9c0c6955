# A 3-D room with obstacle detection (Section II-E in 3-D): the mesh_room
# furniture (trimesh's torus.STL as a ring, box.obj as a cabinet, both
# unmodified under data/ and scaled on load), two spheres and a table, all
# unknown at the start, plus a column flagged `known: true`, known from step 0.
# Four agents sense balls (sigmoid, radius 1.5 m at tau = 0.5) and one a cone
# (sigmoid_fov, 120 degrees, range 2.5 m) about its heading.  A sub-face of
# an obstacle's surface (meshes subdivided to edges of at most half the
# smallest sensing range) becomes known when a vertex, its centroid or its
# point nearest the agent lies in a sensed region; a voxel (a cell of the
# obstacle's mask) when its centre does.  The controller gets the known
# sub-faces for its nearest points and the known voxels as masks; the
# detected fraction is known voxels over mask voxels.
version: 1
name: mesh-room-detect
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
  - sphere: {center: [7.5, 6.5, 1.0], radius: 0.6}
    name: globe
  - box: {min: [3.0, 0.5, 0.0], max: [4.5, 2.0, 1.0]}
    name: table
  - box: {min: [9.2, 7.2, 0.0], max: [9.8, 7.8, 4.0]}
    name: column
    known: true
task:
  type: effective
  demand: 1.0
agents:
  - position: [1.0, 1.0, 1.0]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
  - position: [1.0, 3.0, 1.0]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
  - position: [1.0, 5.0, 1.0]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
  - position: [1.5, 4.0, 2.5]
    descriptor: {type: sigmoid, peak: 1.0, range: 1.5, steepness: 4.0}
  - position: [1.0, 2.0, 3.0]
    heading_deg: 0
    descriptor: {type: sigmoid_fov, peak: 1.0, range: 2.5, steepness: 4.0, fov_deg: 120,
                 angular_steepness: 8.0}
controller:
  beta: 1.0
  weight: {kind: clipped, floor: 10.0}
  obstacle: {r: 0.2, R: 1.0, M: 5.0}
  collision: {omega: 1.0, r: 0.4, R: 1.0, D: 20.0, d: 30.0, M: 100.0}
sensing:
  detection: true
  threshold: 0.5
  occlusion: false
simulation:
  dt: 0.02
  steps: 400

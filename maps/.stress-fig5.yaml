agents:
- descriptor:
    peak: 1.0
    range: 3.0
    steepness: 2.0
    type: sigmoid
  position:
  - 6
  - 5
controller:
  beta: 1.0
  obstacle:
    M: 5.0
    R: 2.0
    r: 0.2
  weight:
    floor: 10.0
    kind: clipped
domain:
  bounds:
  - - 0
    - 0
  - - 20
    - 10
  resolution: 0.2
name: fig5-symmetric-deadlock
obstacles:
- - 1
simulation:
  dt: 0.025
  steps: 400
  stop_when:
    patience: 20
task:
  demand:
  - box:
      max:
      - 16
      - 7
      min:
      - 10
      - 3
    value: 1.0
  type: static
version: 1

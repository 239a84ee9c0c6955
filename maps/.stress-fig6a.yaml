agents:
- descriptor:
    peak: 1.0
    range: 1.5
    steepness: 4.0
    type: sigmoid
  position:
  - 1.0
  - 1.0
- descriptor:
    peak: text
    range: 1.5
    steepness: 4.0
    type: sigmoid
  position:
  - 2.5
  - 1.0
- descriptor:
    peak: 1.0
    range: 1.5
    steepness: 4.0
    type: sigmoid
  position:
  - 1.0
  - 2.5
- descriptor:
    peak: 1.0
    range: 1.5
    steepness: 4.0
    type: sigmoid
  position:
  - 2.5
  - 2.5
- descriptor:
    peak: 1.0
    range: 1.5
    steepness: 4.0
    type: sigmoid
  position:
  - 4.0
  - 1.0
- descriptor:
    peak: 1.0
    range: 1.5
    steepness: 4.0
    type: sigmoid
  position:
  - 1.0
  - 4.0
controller:
  beta: 1.0
  collision:
    D: 30.0
    M: 100.0
    R: 1.0
    d: 40.0
    omega: 1.0
    r: 0.4
  obstacle:
    M: 5.0
    R: 1.0
    r: 0.2
  weight:
    floor: 10.0
    kind: clipped
domain:
  bounds:
  - - 0
    - 0
  - - 20
    - 20
  resolution: 0.2
name: fig6a-detection-effective
obstacles:
- name: corner-wall
  polygon:
  - - 4
    - 6
  - - 9
    - 6
  - - 9
    - 7
  - - 5
    - 7
  - - 5
    - 10
  - - 4
    - 10
- circle:
    center:
    - 12.5
    - 4.5
    radius: 1.2
  name: pillar
- box:
    max:
    - 17.5
    - 11
    min:
    - 15
    - 9
  name: crate
- name: rock
  polygon:
  - - 8
    - 12
  - - 11
    - 11.5
  - - 12
    - 14
  - - 9.5
    - 15.5
  - - 7.5
    - 14
- name: wedge
  polygon:
  - - 3
    - 15
  - - 6
    - 15
  - - 4.5
    - 18
- name: notch
  polygon:
  - - 14
    - 15
  - - 18
    - 15
  - - 18
    - 18
  - - 16.5
    - 16.5
  - - 14
    - 18
sensing:
  detection: true
  occlusion: false
  threshold: 0.5
simulation:
  dt: 0.05
  steps: 2000
task:
  demand: 1.0
  type: effective
version: 1

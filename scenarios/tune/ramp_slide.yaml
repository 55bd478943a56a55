name: ramp_slide
description: >-
  A 5 cm block released near the top of a 25-degree ramp slides down and along
  the floor; it must come to rest 10 to 20 cm past the ramp's foot. How far it
  goes is set by friction, and by how much the landing at the foot dissipates
  (SAP's relaxation time; SAP ignores the Hunt-Crossley dissipation).
duration: 2.5
fixtures:
  - {name: floor, size: [2.0, 1.0, 0.1], pose: {xyz: [0.3, 0.0, -0.05]}}
  # 0.5 m long, 2 cm thick; its top surface meets the floor at x = 0.
  - {name: ramp, size: [0.5, 0.2, 0.02], pose: {xyz: [-0.2308, 0.0, 0.0966], rpy_deg: [0, 25, 0]}}
bodies:
  - {name: block, kind: box, size: [0.05, 0.05, 0.05], mass: 0.2,
     pose: {xyz: [-0.3787, 0.0, 0.2053], rpy_deg: [0, 25, 0]}}
target: {kind: region, body: block, frame: world, low: [0.10, -0.1, 0.0], high: [0.20, 0.1, 0.1]}
parameters:
  - {name: friction, low: 0.15, high: 0.45}
  - {name: relaxation_time, low: 0.005, high: 0.5, log: true}
known_good: {friction: 0.3, relaxation_time: 0.05}
grid: 7

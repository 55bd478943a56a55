name: tilted_plate
description: >-
  A 4 cm box dropped from 3 cm onto a plate tilted by 15 degrees must stop
  within 3 cm of where it lands. It sticks only if friction holds it
  (tan 15 deg = 0.27) and the landing does not set it walking: a box as stiff
  as cardboard (5e7 Pa) on the rigid plate creeps sideways even at friction
  0.9, a softer contact does not.
duration: 2.0
fixtures:
  - {name: plate, size: [0.4, 0.4, 0.02], pose: {xyz: [0.0, 0.0, 0.1], rpy_deg: [0, 15, 0]}}
bodies:
  # 3 cm above the plate's top surface at its centre, aligned with the plate.
  - {name: box, kind: box, size: [0.04, 0.04, 0.04], mass: 0.1,
     pose: {xyz: [0.01553, 0.0, 0.15796], rpy_deg: [0, 15, 0]}}
target: {kind: region, body: box, frame: plate, low: [-0.03, -0.03, 0.0], high: [0.03, 0.03, 0.06]}
parameters:
  - {name: friction, low: 0.05, high: 0.65}
  - {name: hydroelastic_modulus, low: 1.0e+5, high: 1.0e+8, log: true}
known_good: {friction: 0.5, hydroelastic_modulus: 1.0e+6}
grid: 7

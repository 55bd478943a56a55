name: stack_of_three
description: >-
  Three 10 x 10 x 5 cm boxes stacked on the floor must stand still for 2 s: no
  box may move more than 5 mm. Too soft a contact lets the stack sink and
  sway; too long a time step makes it jitter or topple.
duration: 2.0
fixtures:
  - {name: floor, size: [1.0, 1.0, 0.1], pose: {xyz: [0.0, 0.0, -0.05]}}
bodies:
  - {name: bottom, kind: box, size: [0.1, 0.1, 0.05], mass: 0.3, pose: {xyz: [0.0, 0.0, 0.0252]}}
  - {name: middle, kind: box, size: [0.1, 0.1, 0.05], mass: 0.3, pose: {xyz: [0.004, 0.0, 0.0756]}}
  - {name: top, kind: box, size: [0.1, 0.1, 0.05], mass: 0.3, pose: {xyz: [-0.004, 0.0, 0.126]}}
target: {kind: still, tolerance: 0.005}
parameters:
  - {name: hydroelastic_modulus, low: 1.0e+4, high: 1.0e+8, log: true}
  - {name: time_step, low: 0.001, high: 0.032, log: true}
known_good: {hydroelastic_modulus: 5.0e+7, time_step: 0.002}
grid: 6

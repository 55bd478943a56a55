# The planar case of the reference material: foam bricks on PlanarJoints
# (x, z, theta) in the xz plane of bin 0, inside the full 3D plant.
name: clutter_planar
description: Foam bricks falling in the xz plane of bin 0.
seed: 0
scene:
  objects:
    count: 8
    set: foam_brick
  planar: true
  bin_index: 0
physics:
  # SAP with PlanarJoints and hydroelastic bricks is unstable at 4 ms steps here
  # (bricks are ejected); 1 ms is stable and still fast for a handful of bricks.
  time_step: 0.001

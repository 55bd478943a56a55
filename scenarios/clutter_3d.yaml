# The default 3D clutter scene: a random mix of YCB objects, the foam brick and
# procedural primitives dropped into bin 0 and simulated to rest.
name: clutter_3d
description: Random 3D pile of objects from every set, dropped into bin 0.
seed: 0
scene:
  objects:
    count: 10
    set: all
  planar: false
  bin_index: 0
physics:
  time_step: 0.002
  contact_model: hydroelastic_with_fallback
  discrete_contact_approximation: sap

# The clutter-removal benchmark's pile (binpick bench): 5 objects of every set
# dropped into bin 0, cleared by the floating WSG 50 with all three samplers.
name: clutter_bench
description: Clutter-removal protocol, 5-object piles of the all set in bin 0.
seed: 0
scene:
  objects:
    count: 5
    set: all
  bin_index: 0

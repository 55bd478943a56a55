# The robot cell (binpick clear): an iiwa7 with the WSG 50 between the two bins
# clears bin 0 into bin 1 and back. The cameras stand at 60, 120 and 270 degrees
# around each bin (bin frame), out of the arm's way between the bins.
name: station
description: iiwa7 + WSG 50 clearing 10 objects of every set between the two bins.
seed: 0
scene:
  objects:
    count: 10
    set: all
  bin_index: 0
perception:
  rig:
    cameras:
      - {p_BC: [0.225, 0.3897, 0.55]}
      - {p_BC: [-0.225, 0.3897, 0.55]}
      - {p_BC: [0.0, -0.45, 0.55]}

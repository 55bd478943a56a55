# Only the six YCB objects, in a weighted mix that favours the smaller ones.
name: ycb_pile
description: Weighted mix of the YCB objects in bin 0, point contact.
seed: 0
scene:
  objects:
    count: 6
    mix:
      003_cracker_box: 0.5
      004_sugar_box: 1.0
      005_tomato_soup_can: 1.0
      006_mustard_bottle: 1.0
      009_gelatin_box: 1.0
      010_potted_meat_can: 1.0
physics:
  contact_model: point

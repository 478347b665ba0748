# The navigation study (SCIENCE.md §C3-C7): an ESN learns the scripted teacher's wheel
# commands from the simulated robot's camera, off-line, from two demonstration logs
# (esnsweep.studies.navigation.demonstrations; 475 and 880 steps, generated once and cached).
defaults:
  - base_navigation
  - _self_
name: navigation
# img: the 8 x 6 HSV image (144 inputs) | x: the target's horizontal image coordinate
inputs: img
# Train on this log (presented `presentations` times back to back), test on the other.
train_log: 1
presentations: 4
# offline: train and score networks on the logs. online: the same, then every trained
# network drives the simulated robot in closed loop (§C8): `tries` find-and-reach tries each
# and `repeats` time-to-reach runs per start position (esnsweep.studies.navigation.online).
evaluation: offline
tries: 11
repeats: 3

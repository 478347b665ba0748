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
# offline: train and score networks on the logs (a normal sweep). online: the closed-loop
# validation (§C8) of all learners on the simulated robot (esnsweep.studies.navigation.online), with
# `controllers` trained instances per learner, `tries` find-and-reach tries each and
# `repeats` time-to-reach runs per start position.
evaluation: offline
controllers: 11
tries: 11
repeats: 3

# The motor-primitive task (SCIENCE.md §A): a 3-segment planar arm draws a figure eight.
defaults:
  - base_motor_primitives
  - _self_
name: motor_primitives
# task_abs | task_rel | joint_abs | joint_rel
scheme: task_rel
# default | raw | unity  (default: unity for task_*, raw for joint_*; SCIENCE.md §A4)
normalisation: default
# Samples per loop of the figure eight (P).
samples_per_loop: 30
center: [120.0, 120.0]
half_width: 50.0
half_height: 25.0
segment_lengths: [100.0, 80.0, 60.0]
end_orientation: 0.0
elbow: -1


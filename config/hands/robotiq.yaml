# Robotiq 3-finger adaptive gripper: the single source of this hand's facts.
# The study's numbers (skip frames, threshold) are the paper's Table 5.
name: robotiq
description: Robotiq 3-finger adaptive gripper, joint-driven, fully actuated
mjcf: models/robotiq/robotiq.xml
urdf: models/robotiq/robotiq.urdf
hand_frame: palm
dims: {state: 9, action: 11, joints: 11}
actuators: [finger_1_scissor_a, finger_2_scissor_a,
            finger_1_a1, finger_1_a2, finger_1_a3,
            finger_2_a1, finger_2_a2, finger_2_a3,
            finger_middle_a1, finger_middle_a2, finger_middle_a3]
fingertips: [finger_1_tip, finger_2_tip, finger_middle_tip]
finger_labels: [finger_1, finger_2, middle]
action_map: linear
skip_frames: {quasi_static: 150, sequential: 10}
success_threshold_m: 0.015

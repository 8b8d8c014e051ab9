# Robotera XHAND1, right hand: the single source of this hand's facts.
# Actuator order is the order of the joints on the wire (../shared/reference/xhand.md).
# The paper gives no reach-study figures for this hand; the skip frames below are
# the project's choice for its 10 Hz real-world control (50 frames of 2 ms = 0.1 s).
name: xhand
description: Robotera XHAND1 (right), 12 active joints, joint-driven
mjcf: models/xhand/xhand.xml
urdf: models/xhand/xhand.urdf
hand_frame: right_hand_link
dims: {state: 15, action: 12, joints: 12}
actuators: [a_thumb_bend, a_thumb_rota1, a_thumb_rota2, a_index_bend, a_index_1, a_index_2,
            a_mid_1, a_mid_2, a_ring_1, a_ring_2, a_pinky_1, a_pinky_2]
fingertips: [thumb_tip, index_tip, mid_tip, ring_tip, pinky_tip]
finger_labels: [thumb, index, middle, ring, little]
action_map: linear
skip_frames: {quasi_static: 100, sequential: 50}
success_threshold_m: 0.015

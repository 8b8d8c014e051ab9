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
# Gesture cost functions see fingertips [N, 5, 3] in the hand frame above, thumb first.
gesture:
  finger_order: [0, 1, 2, 3, 4]  # gesture index -> fingertips index above
  indices: "0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger"
  frame: "hand frame (right_hand_link): the straight fingers point along -z, +y the palm's side (fingers curl towards +y), +x the thumb's side"
  straight: "fingers: small z (fingertip_position[:, i, 2] down, the fingers point along -z); thumb: large x (fingertip_position[:, 0, 0], out to the side)"
  curled: "fingers: large z and small y, the tip folded up and back towards the palm (a large z alone is only a right angle: the fingers have two links)"
  finger_bases: [thumb_link2, index_link1, mid_link1, ring_link1, pinky_link1]   # fingertips order

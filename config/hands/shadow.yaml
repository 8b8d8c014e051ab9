# Shadow Dexterous Hand E3M5, right: the single source of this hand's facts.
# 24 joints, 20 actuators: each finger's J1 and J2 share one tendon actuator (J0).
name: shadow
description: Shadow Dexterous Hand E3M5 (right), tendon-coupled distal joints, under-actuated
mjcf: models/shadow/shadow.xml
urdf: models/shadow/shadow.urdf
hand_frame: forearm
dims: {state: 15, action: 20, joints: 24}
actuators: [A_WRJ2, A_WRJ1, A_THJ5, A_THJ4, A_THJ3, A_THJ2, A_THJ1,
            A_FFJ4, A_FFJ3, A_FFJ0, A_MFJ4, A_MFJ3, A_MFJ0, A_RFJ4, A_RFJ3, A_RFJ0,
            A_LFJ5, A_LFJ4, A_LFJ3, A_LFJ0]
fingertips: [thtip, fftip, mftip, rftip, lftip]
finger_labels: [thumb, index, middle, ring, little]
action_map: linear
skip_frames: {quasi_static: 200, sequential: 10}
success_threshold_m: 0.015
# Gesture cost functions see fingertips [N, 5, 3] in the hand frame above, thumb first.
gesture:
  finger_order: [0, 1, 2, 3, 4]  # gesture index -> fingertips index above
  indices: "0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger"
  frame: "forearm frame: z along the forearm and the straight fingers, -y the palm's side (fingers curl towards -y), +x the thumb's side"
  straight: "fingers: large z (fingertip_position[:, i, 2] up); thumb: large x (fingertip_position[:, 0, 0], out to the side)"
  curled: "fingers: small z and small |y|: the tip folded back to the palm, not pointing out of it (a finger bent only at its knuckle has small z too, but a large |y|)"
  finger_bases: [thproximal, ffproximal, mfproximal, rfproximal, lfproximal]   # fingertips order

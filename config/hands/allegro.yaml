# Wonik Allegro V3, right hand: the single source of this hand's facts.
name: allegro
description: Wonik Allegro hand V3 (right), joint-driven, fully actuated
mjcf: models/allegro/allegro.xml
urdf: models/allegro/allegro.urdf
hand_frame: palm
dims: {state: 12, action: 16, joints: 16}
actuators: [ffa0, ffa1, ffa2, ffa3, mfa0, mfa1, mfa2, mfa3,
            rfa0, rfa1, rfa2, rfa3, tha0, tha1, tha2, tha3]
fingertips: [ff_tip, mf_tip, rf_tip, th_tip]
finger_labels: [index, middle, ring, thumb]
action_map: linear
skip_frames: {quasi_static: 50, sequential: 10}
success_threshold_m: 0.015
# Gesture cost functions see fingertips [N, 4, 3] in the palm frame, in the
# index order of the paper's Allegro prompt (appendix), so that its functions run as written.
gesture:
  finger_order: [3, 2, 1, 0]     # gesture index -> fingertips index above (thumb, ring, middle, index)
  indices: "0-thumb, 1-ring finger&little finger, 2-middle finger, 3-index finger"
  frame: "palm frame: z along the straight fingers, +x the side the fingers curl to (the palm's front), +y towards the index finger"
  straight: "fingers: large z (fingertip_position[:, i, 2] up); thumb: large y (fingertip_position[:, 0, 1])"
  curled: "fingers: small z and large x, the tip towards the palm"
  finger_bases: [ff_proximal, mf_proximal, rf_proximal, th_proximal]   # fingertips order

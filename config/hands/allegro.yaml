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

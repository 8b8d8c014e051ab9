# MyoHand, a musculoskeletal right hand: the single source of this hand's facts.
# 23 joints driven by 39 muscles (antagonist pairs) on tendons: over-actuated.
name: myohand
description: MyoHand-style musculoskeletal hand (right), 39 muscles on tendons, over-actuated
mjcf: models/myohand/myohand.xml
urdf: models/myohand/myohand.urdf
hand_frame: forearm
dims: {state: 15, action: 39, joints: 23}
actuators: [ECRL, ECRB, ECU, FCR, FCU, PL, PT, PQ,
            FDS2, FDS3, FDS4, FDS5, FDP2, FDP3, FDP4, FDP5,
            EDC2, EDC3, EDC4, EDC5, EDM, EIP, EPL, EPB, FPL, APL, OP,
            RI2, LU_RB2, UI_UB2, RI3, LU_RB3, UI_UB3, RI4, LU_RB4, UI_UB4, RI5, LU_RB5, UI_UB5]
fingertips: [THtip, IFtip, MFtip, RFtip, LFtip]
finger_labels: [thumb, index, middle, ring, little]
# MyoSuite's map from a normalised action a to a muscle activation: 1 / (1 + exp(-5 (a - 0.5)))
action_map: myosuite_sigmoid
# Frames of this model's 2 ms timestep. Sequential: 25 = 50 ms an action, the paper's "5 frames" counted
# in the authors' 10 ms frames (their code holds an action 10 of them, 0.1 s; modex-facts.md). 5 frames of
# 2 ms (10 ms, used until 2026-12-21) left the tips' motion to hidden velocities and activations: the
# inverse model learned nothing (action MAE 0.501) and MoDex reached 74 %; docs/results.md has the measurements.
skip_frames: {quasi_static: 100, sequential: 25}
success_threshold_m: 0.0125
# Gesture cost functions see fingertips [N, 5, 3] in the hand frame above, thumb first.
gesture:
  finger_order: [0, 1, 2, 3, 4]  # gesture index -> fingertips index above
  indices: "0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger"
  frame: "forearm frame: z along the forearm and the straight fingers, -y the palm's side (fingers curl towards -y), +x the thumb's side"
  straight: "fingers: large z (fingertip_position[:, i, 2] up); thumb: large x (fingertip_position[:, 0, 0], out to the side)"
  curled: "fingers: the tip close to the wrist joint, which is at (0, 0, 0.22): torch.norm(fingertip_position[:, i] - torch.tensor([0.0, 0.0, 0.22]), dim=-1) about 0.06-0.08 in a fist, 0.17 straight; small z alone is also had by flexing the wrist, which the distance to the wrist ignores"
  finger_bases: [proximal_thumb, proxph2, proxph3, proxph4, proxph5]   # fingertips order

# Gesture library of the myohand hand: cost functions (TorchScript subset) and their geometric checks.
# The paper's Allegro functions (config/gestures/allegro.yaml) written for this hand's
# conventions (config/hands/myohand.yaml, gesture section).
hand: myohand
gestures:
  - name: thumbs_up
    description: thumbs up
    origin: project exemplar (the paper's thumbs-up, this hand's directions)
    exemplar: true
    check: {extended: [thumb], curled: [index, middle, ring, little]}
    source: |
      def gesture_thumbup_myohand(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for myohand
          indices: 0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger
          '''
          # loss that forces the thumb to be straight
          loss1 = -fingertip_position[:,0,0]
          # loss that forces the index, middle, ring and little fingers to curl: tips close to the wrist at (0, 0, 0.22)
          loss2 = torch.norm(fingertip_position[:,1:] - torch.tensor([0.0, 0.0, 0.22]), dim=-1).mean(dim=-1)
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2
          return loss
  - name: ok
    description: OK
    origin: project exemplar (the paper's OK, this hand's directions)
    exemplar: true
    check: {touch: [[thumb, index]], extended: [middle, ring, little]}
    source: |
      def gesture_ok_myohand(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for myohand
          indices: 0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger
          '''
          # loss that forces the tips of thumb and index finger to be close together
          loss1 = torch.norm(fingertip_position[:,0] - fingertip_position[:,1], dim=-1)
          # loss that forces the middle, ring and little fingers to be straight
          loss2 = -fingertip_position[:,2:, 2].mean(dim=-1)
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2
          return loss
  - name: scissors
    description: scissors
    origin: project (the paper's generated scissors, for five fingers)
    check: {touch: [[thumb, ring]], extended: [index, middle], curled: [little]}
    source: |
      def gesture_scissors_myohand(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for myohand
          indices: 0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger
          '''
          # loss that forces the tips of thumb and ring finger to be close together
          loss1 = torch.norm(fingertip_position[:,0] - fingertip_position[:,3], dim=-1)
          # loss that forces the index finger and middle finger to be straight
          loss2 = -fingertip_position[:,1:3, 2].mean(dim=-1)
          # loss that forces the little finger to curl towards palm (small z: pulled towards the wrist instead, it takes the ring finger off the thumb)
          loss3 = fingertip_position[:,4, 2]
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2 + 1. * loss3
          return loss
  - name: rock_and_roll
    description: rock and roll
    origin: project (the paper's generated rock-and-roll, for five fingers)
    check: {touch: [[thumb, middle]], extended: [index, little]}
    source: |
      def gesture_rockandroll_myohand(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for myohand
          indices: 0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger
          '''
          # loss that forces the tips of thumb, middle finger and ring finger to be close together
          loss1 = (torch.norm(fingertip_position[:,0] - fingertip_position[:,2], dim=-1) + torch.norm(fingertip_position[:,0] - fingertip_position[:,3], dim=-1)) / 2
          # loss that forces the index finger and little finger to be straight
          loss2 = -(fingertip_position[:,1, 2] + fingertip_position[:,4, 2])/2
          # combine the losses for all fingers
          loss = loss1 + 1. * loss2
          return loss
  - name: call
    description: call me (thumb and little finger out)
    origin: project (the paper's generated call, for five fingers)
    check: {extended: [thumb, little], curled: [index, middle, ring]}
    source: |
      def gesture_call_myohand(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for myohand
          indices: 0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger
          '''
          # loss that forces the thumb to be straight
          loss1 = -fingertip_position[:,0,0]
          # loss that forces the little finger to be straight
          loss2 = -fingertip_position[:,4, 2]
          # loss that forces the index, middle and ring fingers to curl: tips close to the wrist at (0, 0, 0.22)
          loss3 = torch.norm(fingertip_position[:,1:4] - torch.tensor([0.0, 0.0, 0.22]), dim=-1).mean(dim=-1)
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2 + 1. * loss3
          return loss
  - name: finger_gun
    description: finger gun (thumb up, index pointing, the others curled)
    origin: project
    check: {extended: [thumb, index], curled: [middle, ring, little]}
    source: |
      def gesture_fingergun_myohand(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for myohand
          indices: 0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger
          '''
          # loss that forces the thumb to be straight
          loss1 = -fingertip_position[:,0,0]
          # loss that forces the index finger to be straight
          loss2 = -fingertip_position[:,1, 2]
          # loss that forces the middle, ring and little fingers to curl: tips close to the wrist at (0, 0, 0.22)
          loss3 = torch.norm(fingertip_position[:,2:] - torch.tensor([0.0, 0.0, 0.22]), dim=-1).mean(dim=-1)
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2 + 1. * loss3
          return loss

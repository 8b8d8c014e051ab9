# Gesture library of the shadow hand: cost functions (TorchScript subset) and their geometric checks.
# The paper's Allegro functions (config/gestures/allegro.yaml) written for this hand's
# conventions (config/hands/shadow.yaml, gesture section).
hand: shadow
gestures:
  - name: thumbs_up
    description: thumbs up
    origin: project exemplar (the paper's thumbs-up, this hand's directions)
    exemplar: true
    check: {extended: [thumb], curled: [index, middle, ring, little]}
    source: |
      def gesture_thumbup_shadow(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for shadow
          indices: 0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger
          '''
          # loss that forces the thumb to be straight
          loss1 = -fingertip_position[:,0,0]
          # loss that forces the index, middle, ring and little fingers to curl back to the palm: tip low (small z) and not sticking out of it (small |y|); the least curled one counts
          loss2 = torch.amax((fingertip_position[:,1:, 2] + torch.abs(fingertip_position[:,1:, 1])), dim=-1)
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2
          return loss
  - name: ok
    description: OK
    origin: project exemplar (the paper's OK, this hand's directions)
    exemplar: true
    check: {touch: [[thumb, index]], extended: [middle, ring, little]}
    source: |
      def gesture_ok_shadow(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for shadow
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
      def gesture_scissors_shadow(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for shadow
          indices: 0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger
          '''
          # loss that forces the tips of thumb and ring finger to be close together
          loss1 = torch.norm(fingertip_position[:,0] - fingertip_position[:,3], dim=-1)
          # loss that forces the index finger and middle finger to be straight
          loss2 = -fingertip_position[:,1:3, 2].mean(dim=-1)
          # loss that forces the little finger to curl back to the palm: tip low (small z) and not sticking out of it (small |y|)
          loss3 = (fingertip_position[:,4, 2] + torch.abs(fingertip_position[:,4, 1]))
          # combine the losses for all fingers (the touch counts twice: folding the little finger pulls the ring finger away from the thumb)
          loss = 2. * loss1 + 1. * loss2 + 1. * loss3
          return loss
  - name: rock_and_roll
    description: rock and roll
    origin: project (the paper's generated rock-and-roll, for five fingers)
    check: {touch: [[thumb, middle]], extended: [index, little]}
    source: |
      def gesture_rockandroll_shadow(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for shadow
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
      def gesture_call_shadow(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for shadow
          indices: 0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger
          '''
          # loss that forces the thumb to be straight
          loss1 = -fingertip_position[:,0,0]
          # loss that forces the little finger to be straight
          loss2 = -fingertip_position[:,4, 2]
          # loss that forces the index, middle and ring fingers to curl back to the palm: tip low (small z) and not sticking out of it (small |y|); the least curled one counts
          loss3 = torch.amax((fingertip_position[:,1:4, 2] + torch.abs(fingertip_position[:,1:4, 1])), dim=-1)
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2 + 1. * loss3
          return loss
  - name: finger_gun
    description: finger gun (thumb up, index pointing, the others curled)
    origin: project
    check: {extended: [thumb, index], curled: [middle, ring, little]}
    source: |
      def gesture_fingergun_shadow(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for shadow
          indices: 0-thumb, 1-index finger, 2-middle finger, 3-ring finger, 4-little finger
          '''
          # loss that forces the thumb to be straight
          loss1 = -fingertip_position[:,0,0]
          # loss that forces the index finger to be straight
          loss2 = -fingertip_position[:,1, 2]
          # loss that forces the middle, ring and little fingers to curl back to the palm: tip low (small z) and not sticking out of it (small |y|); the least curled one counts
          loss3 = torch.amax((fingertip_position[:,2:, 2] + torch.abs(fingertip_position[:,2:, 1])), dim=-1)
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2 + 1. * loss3
          return loss

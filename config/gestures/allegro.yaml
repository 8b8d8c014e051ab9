# Gesture library of the allegro hand: cost functions (TorchScript subset) and their geometric checks.
# thumbs_up and ok are the paper's two exemplars, scissors, rock_and_roll and call
# the functions GPT-4 generated (appendix, "Gesture Generation Details"), as printed.
hand: allegro
gestures:
  - name: thumbs_up
    description: thumbs up
    origin: paper exemplar
    exemplar: true
    check: {extended: [thumb], curled: [index, middle, ring]}
    source: |
      def gesture_thumbup_allegro(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for allegro
          indices: indexs: 0-thumb, 1-ring finger&little finger, 2-middle finger, 3-index finger
          '''
          # loss that forces the thumb to be straight
          loss1 = -fingertip_position[:,0,1]
          # loss that forces the index finger, middle finger and ring finger to curl towards palm
          loss2 = fingertip_position[:,1:, 2].mean(-1)
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2
          return loss
  - name: ok
    description: OK
    origin: paper exemplar
    exemplar: true
    check: {touch: [[thumb, index]], extended: [middle, ring]}
    source: |
      def gesture_ok_allegro(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for allegro
          indices: 0-thumb, 1-ring finger&little finger, 2-middle finger, 3-index finger
          '''
          # loss that forces the tips of thumb and index finger to be close together
          loss1 = torch.norm(fingertip_position[:,0] - fingertip_position[:,3], dim=-1)
          # loss that forces the middle finger and ring finger to be straight
          loss2 =  -fingertip_position[:,1:3, 2].mean(dim=-1)
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2
          return loss
  - name: scissors
    description: scissors
    origin: paper generated
    check: {touch: [[thumb, ring]], extended: [index, middle]}
    source: |
      def gesture_scissors_allegro(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for allegro
          indices: 0-thumb, 1-ring finger&little finger, 2-middle finger, 3-index finger
          '''
          # loss that forces the tips of thumb, ring finger and little finger to be close together
          loss1 = torch.norm(fingertip_position[:,0] - fingertip_position[:,1], dim=-1)
          # loss that forces the index finger and middle finger to be straight
          loss2 =  -fingertip_position[:,2:4, 2].mean(dim=-1)
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2
          return loss
  - name: rock_and_roll
    description: rock and roll
    origin: paper generated
    check: {touch: [[thumb, middle]], extended: [index, ring]}
    source: |
      def gesture_rockandroll_allegro(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for allegro
          indices: 0-thumb, 1-ring finger&little finger, 2-middle finger, 3-index finger
          '''
          # loss that forces the tips of thumb and middle finger to be close together
          loss1 = torch.norm(fingertip_position[:,0] - fingertip_position[:,2], dim=-1)
          # loss that forces the index finger, ring finger and little finger to be straight
          loss2 = - (fingertip_position[:,1, 2] + fingertip_position[:,3,2])/2
          # combine the losses for all fingers
          loss = loss1 + 1. * loss2
          return loss
  - name: call
    description: call me (thumb and little finger out)
    origin: paper generated
    check: {extended: [thumb, ring], curled: [index, middle]}
    source: |
      def gesture_call_allegro(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for allegro
          indices: 0-thumb, 1-ring finger&little finger, 2-middle finger, 3-index finger
          '''
          # loss that forces the tips of thumb to be straight
          loss1 = -fingertip_position[:,0,1]
          # loss that forces the little finger to be straight
          loss2 = fingertip_position[:,1, 0]
          # loss that forces the index finger and middle finger to curl towards palm
          loss3 = fingertip_position[:,2:, 2].mean(-1)
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2 + 1. * loss3
          return loss
  - name: finger_gun
    description: finger gun (thumb up, index pointing, the others curled)
    origin: project
    check: {extended: [thumb, index], curled: [middle, ring]}
    source: |
      def gesture_fingergun_allegro(fingertip_position):
          '''
          num_envs (1) x finger_num x 3
          for allegro
          indices: 0-thumb, 1-ring finger&little finger, 2-middle finger, 3-index finger
          '''
          # loss that forces the thumb to be straight
          loss1 = -fingertip_position[:,0,1]
          # loss that forces the index finger to be straight
          loss2 = -fingertip_position[:,3,2]
          # loss that forces the middle finger and ring finger to curl towards palm
          loss3 = fingertip_position[:,1:3,2].mean(-1)
          # combine the losses for all fingers
          loss = 1. * loss1 + 1. * loss2 + 1. * loss3
          return loss

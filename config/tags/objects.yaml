# The paper's real-world objects (cube, cylinder, orange), tracked with
# tag36h11 tags (print them from the family's images at the sizes below:
# size is the edge of the black square, in metres).
#
# Object frames: z is the axis the in-hand rotation turns about; the state's
# yaw is the rotation about it (docs/vision.md).
family: tag36h11
decimation: 2.0       # quads on a half-size image: ~4x faster, refine_edges keeps the accuracy
threads: 1
blur: 0.0
refine_edges: true
decode_sharpening: 0.25
max_hamming: 1        # one bit error corrected: fewer false ids than the library's 2
min_decision_margin: 20

# Single tags: the pose is the tag's own frame.
tags:
  - {id: 20, size: 0.025, name: orange}   # one tag stuck on the top of the orange

# Bundles: several tags on one rigid object; position/rpy place each tag's
# frame (z out of the printed face) in the object's frame.
bundles:
  # 50 mm cube, frame at its centre, a 40 mm tag on the top and on each side face
  - name: cube
    tags:
      - {id: 0, size: 0.04, position: [0.0, 0.0, 0.025], rpy: [0.0, 0.0, 0.0]}                   # top (+z)
      - {id: 1, size: 0.04, position: [0.0, -0.025, 0.0], rpy: [1.5707963, 0.0, 0.0]}            # -y face
      - {id: 2, size: 0.04, position: [0.025, 0.0, 0.0], rpy: [1.5707963, 0.0, 1.5707963]}       # +x face
      - {id: 3, size: 0.04, position: [0.0, 0.025, 0.0], rpy: [1.5707963, 0.0, 3.1415927]}       # +y face
      - {id: 4, size: 0.04, position: [-0.025, 0.0, 0.0], rpy: [1.5707963, 0.0, -1.5707963]}     # -x face
  # cylinder (60 mm diameter, 80 mm tall), frame at its centre, axis z:
  # a 40 mm tag on the top cap, the pose given at the centre 40 mm below it
  - name: cylinder
    tags:
      - {id: 10, size: 0.04, position: [0.0, 0.0, 0.04], rpy: [0.0, 0.0, 0.0]}

# The objects' bodies, for the simulated XHAND scenes (scripts/generate_hand_models.py
# writes models/xhand/scene_<name>.xml from these; the tracker ignores this part).
# shape: MuJoCo geom type; size: its size (box half edges, cylinder radius and half
# height, sphere radius); mass in kg; top_tag: the tag on the face the camera sees
# (a bundle's tag there, or a single tag, which then sits on the object's top).
objects:
  cube:     {shape: box, size: [0.025, 0.025, 0.025], mass: 0.08, rgba: [0.9, 0.9, 0.88, 1], top_tag: 0}   # 50 mm, printed PLA
  orange:   {shape: sphere, size: [0.0375], mass: 0.15, rgba: [1.0, 0.55, 0.1, 1], top_tag: 20}           # 75 mm, a medium orange
  cylinder: {shape: cylinder, size: [0.03, 0.04], mass: 0.12, rgba: [0.9, 0.9, 0.88, 1], top_tag: 10}       # 60 mm x 80 mm

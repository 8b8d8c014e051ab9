# sim_camera_node's pose for the XHAND scenes seen at a slant (docs/real_inhand.md,
# "A tilted camera"): 0.40 m from the cube's rest, 45 degrees from vertical, on the
# wrist's side (-y; the fingers lie along +y), so that a side face of the cube (its
# tags 1-4, config/tags/objects.yaml) stays in view while a finger covers the top.
# The default pose (no file) is straight above the palm. World frame, metres.
#   roslaunch modex real_inhand.launch camera_pose:=tilted
#   rosrun modex modex eval rotate-sim --camera tilted
position: [-0.005, -0.19, 0.30]
look_at: [-0.005, 0.09, 0.015]
up: [0.0, 1.0, 0.0]

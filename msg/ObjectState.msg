# The paper's real-world object state from the tag tracker (see docs/vision.md).
# u, v: the object's origin projected into the image, as a fraction of the
#       image width / height (0 = left / top edge, 1 = right / bottom edge).
# yaw:  rotation about the object's (tag's) own z axis, radians in (-pi, pi],
#       0 when the object faces the camera upright (its x along the image's u).
# visible: false when no tag of the object was seen in this image; u, v, yaw
#       then repeat the last values seen (0 before the first sighting).
std_msgs/Header header
string name
float64 u
float64 v
float64 yaw
bool visible

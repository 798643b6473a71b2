# control_msgs/msg/JointTolerance, field for field as upstream control_msgs (jazzy).
# How far position, velocity and acceleration may vary from the setpoints.
# 0: unspecified (the default applies); -1: erased (no restriction).

string name
float64 position  # in radians or meters (for a revolute or prismatic joint, respectively)
float64 velocity  # in rad/sec or m/sec
float64 acceleration  # in rad/sec^2 or m/sec^2

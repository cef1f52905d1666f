# Net effect of a single contact (same fields as tactile_toolbox's tactile_msgs/TactileContact).

# link frame and time of the contact
std_msgs/Header header

string name
# contact point location
geometry_msgs/Point position
# surface normal at the contact point
geometry_msgs/Vector3 normal
# wrench applied through the contact point, expressed in the reference frame
geometry_msgs/Wrench wrench

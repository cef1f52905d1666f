# Contacts extracted from raw tactile data (same fields as tactile_toolbox's tactile_msgs/TactileContacts).

# link frame the contacts refer to
std_msgs/Header header
tactile_msgs/TactileContact[] contacts

# Raw tactile data of one or more named sensor arrays (same fields as tactile_toolbox's tactile_msgs/TactileState).
# touchstack: one ChannelFloat32 per pad, values row-major (rows x cols); pad geometry and units are served by the
# device node's info queryable.

std_msgs/Header header

sensor_msgs/ChannelFloat32[] sensors

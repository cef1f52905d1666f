# BioTac frames of one hand (or one SPI bus), after biotac_sensors/BioTacHand.
# header.stamp is the device time of the frame; hand_id names the device.

std_msgs/Header header
string hand_id
touchstack_msgs/BioTacData[] bt_data

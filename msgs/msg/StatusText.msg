# A STATUSTEXT message of the vehicle. Published by mavlink_bridge on /uav/statustext.

uint8 EMERGENCY=0
uint8 ALERT=1
uint8 CRITICAL=2
uint8 ERROR=3
uint8 WARNING=4
uint8 NOTICE=5
uint8 INFO=6
uint8 DEBUG=7

std_msgs/Header header      # stamp: receive time
uint8 severity              # MAV_SEVERITY, as the constants above
string text                 # the status text (chunks joined when sent in parts)

# One MAVLink frame exactly as received, so that a bag keeps the original telemetry.
# Published by mavlink_bridge on /uav/mavlink/from for every valid frame.

std_msgs/Header header      # stamp: receive time; frame_id: link address
uint8[] data                # the whole frame, start byte to checksum (and signature when signed), unchanged
uint8 sysid                 # sender system id
uint8 compid                # sender component id
uint32 msgid                # message id (24 bits in MAVLink 2)
uint8 sequence              # packet sequence number
uint8 version               # MAVLink protocol version of the frame: 1 or 2
bool is_signed               # the frame carries a MAVLink 2 signature

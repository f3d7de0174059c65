# Identity and mode of the MAVLink vehicle, from its HEARTBEAT.
# Published by mavlink_bridge on /uav/state with latched QoS (reliable, transient local).

std_msgs/Header header      # stamp: receive time of the latest HEARTBEAT (or of the connection change)
bool connected              # a HEARTBEAT of the target system arrived within the heartbeat timeout
bool armed                  # MAV_MODE_FLAG_SAFETY_ARMED set in base_mode
bool guided                 # MAV_MODE_FLAG_GUIDED_ENABLED set in base_mode
string mode                 # flight mode name decoded from custom_mode for the autopilot, else "CUSTOM(<n>)"
uint8 base_mode             # HEARTBEAT base_mode (MAV_MODE_FLAG bits)
uint32 custom_mode          # HEARTBEAT custom_mode (autopilot specific)
uint8 system_status         # MAV_STATE (0 uninit ... 4 active ... 8 flight termination)
uint8 vehicle_type          # MAV_TYPE (1 = fixed wing)
uint8 autopilot             # MAV_AUTOPILOT (3 = ArduPilot, 12 = PX4)
uint8 mavlink_version       # HEARTBEAT mavlink_version field
uint8 sysid                 # MAVLink system id of the vehicle
uint8 compid                # MAVLink component id of the vehicle

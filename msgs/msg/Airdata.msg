# Air data of the vehicle, from VFR_HUD. Published by mavlink_bridge on /uav/airdata.

std_msgs/Header header      # stamp: receive time; frame_id: base_link
float64 airspeed            # indicated airspeed [m/s]
float64 groundspeed         # speed over ground [m/s]
float64 heading             # compass heading, clockwise from true north [rad], 0 .. 2 pi
float64 climb_rate          # vertical speed, positive up [m/s]
float64 altitude            # altitude above mean sea level [m]
float64 throttle            # throttle setting [1], 0 .. 1

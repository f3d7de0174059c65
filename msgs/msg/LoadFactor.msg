# Load factor of one sample compared with the structural limits.
# Published by the loads monitor on /loads/load_factor.
# n_z is the body-normal specific force over standard gravity: +1 in level flight
# (n_z = -a_z,FRD / g0 = a_z,FLU / g0, g0 = 9.80665 m/s^2).

uint8 OK=0                  # |n_z| below the warning fraction of the limit load factors
uint8 WARNING=1             # n_z beyond the warning fraction of a limit, within the limit
uint8 LIMIT_EXCEEDED=2      # n_z beyond a limit load factor, within the ultimate
uint8 ULTIMATE_EXCEEDED=3   # n_z beyond an ultimate load factor (limit x factor of safety)

std_msgs/Header header                # stamp: time of the IMU sample; frame_id: base_link (FLU)
float64 n_z                           # load factor used for the comparison, after the filter [g]
float64 n_z_raw                       # unfiltered load factor of the sample [g]
float64 limit_positive                # positive limit load factor [g] (paper: +2.5)
float64 limit_negative                # negative limit load factor [g] (paper: -1.0)
float64 ultimate_positive             # positive ultimate load factor [g] (limit x factor of safety)
float64 ultimate_negative             # negative ultimate load factor [g]
float64 skeleton_stress               # estimated peak skeleton stress at this n_z [Pa]
float64 skeleton_allowable            # allowable skeleton stress (PLA yield) [Pa]
float64 skin_deflection               # estimated peak skin out-of-plane deflection at this n_z [m]
float64 skin_deflection_allowable     # allowable skin deflection (0.5 % of chord) [m]
float64 margin_of_safety_load         # load-factor margin of safety against the limit on the side of n_z [1]
float64 margin_of_safety_skeleton     # allowable / (stress x factor of safety) - 1 [1]
float64 margin_of_safety_skin         # allowable / deflection - 1 [1]
float64 margin_of_safety              # smallest of the three margins [1]
uint8 status                          # OK, WARNING, LIMIT_EXCEEDED or ULTIMATE_EXCEEDED
bool wing_locked                      # /wing/lock_status said every unit was locked at this sample

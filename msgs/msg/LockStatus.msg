# Snap-fit lock status of every unit of the morphing segment (paper section 2.3).
# Published by wing_deploy_sim on /wing/lock_status with latched QoS (reliable, transient local,
# depth 1), so a late subscriber gets the current status.

std_msgs/Header header            # stamp: time of the latest change; frame_id: wing root rib frame
uint16 unit_count                 # number of units N
uint16 locked_count               # number of units whose lock_state is LOCKED
bool released                     # the wing was released (the deployment started); false while stowed
bool all_locked                   # true when locked_count == unit_count
uint8[] lock_state                # per-unit UnitState lock constant (UNLOCKED, LOCKED, LOCK_FAILED), index 0 = root unit
float64[] lock_time               # per-unit lock instant after release [s]; NaN while UNLOCKED
float64[] lock_kinetic_energy     # per-unit kinetic energy at the lock instant [J]; NaN while UNLOCKED
float64[] snap_fit_energy         # per-unit snap-fit energy absorption that lock_kinetic_energy was compared with [J]

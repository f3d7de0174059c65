# State of one Sarrus-linkage unit of the spanwise morphing segment.
# Units are numbered from the wing root outwards: index 1 is the root unit (mounted on the
# common rib of the fixed inner wing), index N the tip unit.
# The rod angle theta is measured between a rotating rod and the span line (paper section 3.1):
# theta = pi/2 rad when the unit is fully folded, 0 rad when fully expanded.

# Lock states.
uint8 UNLOCKED=0     # the snap-fit has not engaged yet (folded or still deploying)
uint8 LOCKED=1       # theta reached 0 with enough kinetic energy to close the snap-fit
uint8 LOCK_FAILED=2  # theta reached 0 with less kinetic energy than the snap-fit absorbs

uint16 index                 # unit number: 1 = root unit ... N = tip unit
float64 theta                # rod angle to the span line [rad]; pi/2 folded, 0 expanded
float64 theta_rate           # d(theta)/dt [rad/s]; negative while the unit opens
float64 rib_spacing          # distance between the unit's two ribs along the span [m] (66 mm folded, 144 mm expanded)
uint8 lock_state             # UNLOCKED, LOCKED or LOCK_FAILED
float64 lock_time            # time of the lock event, after release [s]; NaN while UNLOCKED
float64 lock_kinetic_energy  # kinetic energy of the unit at the lock instant [J]; NaN while UNLOCKED

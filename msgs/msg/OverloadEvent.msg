# One episode of load beyond a threshold. Published by the loads monitor on /loads/events,
# once when the episode starts (in_progress true) and once when it ends.

uint8 WARNING=1             # beyond the warning fraction of a limit load factor
uint8 LIMIT_EXCEEDED=2      # beyond a limit load factor
uint8 ULTIMATE_EXCEEDED=3   # beyond an ultimate load factor
uint8 CRITICAL=4            # the wing carried load while not every unit was locked

std_msgs/Header header            # stamp: time of publication
uint8 kind                        # WARNING, LIMIT_EXCEEDED, ULTIMATE_EXCEEDED or CRITICAL
string description                # human-readable summary of the episode
builtin_interfaces/Time start     # first sample beyond the threshold
builtin_interfaces/Time end       # first sample back within the threshold (equal to start while in progress)
float64 duration                  # end - start [s]
float64 peak_n_z                  # largest |n_z| during the episode, with its sign [g]
builtin_interfaces/Time peak_time # time of peak_n_z
float64 limit                     # the threshold crossed [g], with its sign
bool wing_locked                  # every unit was locked during the whole episode
bool in_progress                  # true while the episode lasts, false in the closing message

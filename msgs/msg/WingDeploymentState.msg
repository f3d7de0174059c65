# Deployment state of the spanwise morphing wing segment (one wing half).
# Published by wing_deploy_sim on /wing/deployment_state.

# Deployment phases.
uint8 STOWED=0           # folded, held by the dragrope; not released yet
uint8 DEPLOYING=1        # released; at least one unit is still moving
uint8 DEPLOYED_LOCKED=2  # every unit reached theta = 0 and its snap-fit engaged
uint8 FAULT=3            # every unit stopped, but at least one snap-fit failed to lock

std_msgs/Header header            # stamp: time of this state; frame_id: wing root rib frame (x along the span, outwards)
uint8 phase                       # STOWED, DEPLOYING, DEPLOYED_LOCKED or FAULT
float64 time_since_release        # time since the release command [s]; 0 while STOWED
float64 morphing_segment_length   # spanwise length of the morphing segment, sum of the rib spacings [m]
float64 semi_span                 # fixed inner segment plus morphing segment, root to tip of one wing half [m]
float64 span_ratio                # current semi-span divided by the fully folded semi-span [1]
string model                      # dynamics model in use: paper-chain, nonlinear or coupled
UnitState[] units                 # per-unit state, index 1 (root) first

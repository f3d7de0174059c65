# Spanwise geometry of the morphing segment. Published by wing_deploy_sim on /wing/span.

std_msgs/Header header            # stamp: time of this geometry; frame_id: wing root rib frame
float64[] rib_spacing             # per-unit rib spacing [m], index 0 = root unit (unit 1)
float64 morphing_segment_length   # sum of the rib spacings [m]
float64 semi_span                 # fixed inner segment plus morphing segment [m]
float64 extension_fraction        # (length - folded length) / (expanded length - folded length) [1]: 0 folded .. 1 expanded

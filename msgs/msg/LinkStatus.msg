# Health of one MAVLink link. Published by mavlink_bridge on /uav/link at 1 Hz.

std_msgs/Header header      # stamp: time of this report
string url                  # link address, e.g. udpin:0.0.0.0:14550
bool connected              # the target's HEARTBEAT arrived within the heartbeat timeout
float64 heartbeat_age       # time since the target's last HEARTBEAT [s]; +inf before the first
uint32 reconnects           # times the transport was re-opened after a drop
uint64 frames_received      # valid frames, all peers
uint64 frames_lost          # frames lost by sequence gap, all peers
float64 loss_fraction       # frames_lost / (frames_received + frames_lost) [1]
uint64 crc_errors           # well-framed frames whose checksum failed
uint64 parse_errors         # bytes or frames that could not be framed (junk, bad lengths, truncation)
uint64 unknown_msgids       # well-framed frames with a message id the dialect does not know (CRC unverifiable)
uint64 signature_errors     # frames rejected by MAVLink 2 signing (unsigned, bad signature, replayed)
uint64 bytes_received       # all bytes read from the transport [bytes]
float64 receive_rate        # valid frames per second over the last rate window [1/s]
float64 byte_rate           # bytes per second over the last rate window [bytes/s]
LinkPeer[] peers            # per (sysid, compid) statistics

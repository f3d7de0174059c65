# Link statistics for one MAVLink (sysid, compid) seen on a link. Part of LinkStatus.

uint8 sysid                 # MAVLink system id
uint8 compid                # MAVLink component id
uint64 frames_received      # valid frames received from this peer
uint64 frames_lost          # frames missing by sequence-number gap (mod 256, across the 255 -> 0 wrap)
float64 loss_fraction       # frames_lost / (frames_received + frames_lost) [1]
uint64 crc_errors           # frames with this header sysid/compid whose checksum failed
uint64 signature_errors     # frames rejected by MAVLink 2 signing (unsigned or wrongly signed)
uint64 bytes_received       # bytes of valid frames [bytes]
float64 receive_rate        # valid frames per second over the last rate window [1/s]
float64 last_seen_age       # time since the last valid frame [s]
uint32[] msg_ids            # message ids seen from this peer
float64[] msg_rates         # receive rate of each message id in msg_ids over the last rate window [1/s]

"""Benchmark (not a test): CPU cost of `morphwing monitor --url` against the simulated UAV,
side by side with pymavlink merely decoding the same stream, in one run.

    . tests/setup-env.sh
    cargo build --release --workspace --all-targets
    python3 tests/bench/monitor/bench_monitor.py [--speedup 1,10] [--seconds 20] [--screen]

For each speed-up: uav-sim on udpin, then on the same port the monitor (plain mode, or with
--screen its dashboard in a tmux pane at 10 Hz) and a pymavlink process that decodes every
message and does nothing else. Reports, per process, CPU seconds over the window (utime + stime
from /proc), CPU %, frames received and microseconds of CPU per frame, and the ratio
monitor / pymavlink. The monitor does more per frame (framing with resynchronisation, link
statistics, the MAVROS conversion, the loads evaluation, the screen). Prints the CPU model and
load average: the machine is shared, so compare ratios from one run, not absolute figures
across runs.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(os.path.abspath(__file__)).parent.parent.parent.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
TICK = os.sysconf("SC_CLK_TCK")

DECODER = r"""
import os, sys, time
os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav
c = mavutil.mavlink_connection(sys.argv[1], source_system=254, source_component=190, dialect="ardupilotmega")
n = 0
end = time.monotonic() + float(sys.argv[2])
next_hb = 0.0
while time.monotonic() < end:
    if time.monotonic() >= next_hb:
        c.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        next_hb = time.monotonic() + 1.0
    m = c.recv_match(blocking=True, timeout=0.1)
    if m is not None and m.get_type() != "BAD_DATA":
        n += 1
print(n)
"""


def cpu_s(pid: int) -> float:
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / TICK


def free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def cpu_model() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def run(binary: Path, speedup: float, seconds: float, screen: bool):
    port = free_port()
    sim = subprocess.Popen([binary, "node", "uav-sim", "--url", f"udpin:127.0.0.1:{port}", "--speedup", str(speedup)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    tmux_sock = None
    pidfile = Path(tempfile.mkstemp(prefix="bench_monitor_pid_")[1])
    mon_cmd = [str(binary), "monitor", "--url", f"udpout:127.0.0.1:{port}", "--duration", str(seconds + 6)]
    if screen:
        if shutil.which("tmux") is None:
            sys.exit("tmux is not installed: --screen needs it")
        tmux_sock = f"bench-monitor-{os.getpid()}"
        cmd = "echo $$ > {} && exec {}".format(pidfile, " ".join(mon_cmd))
        subprocess.run(["tmux", "-u", "-L", tmux_sock, "-f", "/dev/null", "new-session", "-d", "-x", "160", "-y", "48",
                        "sh", "-c", cmd], check=True)
        time.sleep(0.5)
        mon_pid = int(pidfile.read_text().strip())
        mon = None
    else:
        mon = subprocess.Popen(mon_cmd + ["--plain"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        mon_pid = mon.pid
    dec = subprocess.Popen([sys.executable, "-c", DECODER, f"udpout:127.0.0.1:{port}", str(seconds + 4)],
                           stdout=subprocess.PIPE, text=True)
    time.sleep(3.0)  # connection, stream requests, rates settled
    m0, d0, s0, t0 = cpu_s(mon_pid), cpu_s(dec.pid), cpu_s(sim.pid), time.monotonic()
    time.sleep(seconds)
    m1, d1, s1, t1 = cpu_s(mon_pid), cpu_s(dec.pid), cpu_s(sim.pid), time.monotonic()
    frames_total = int(dec.communicate(timeout=30)[0].strip() or 0)
    wall = t1 - t0
    # pymavlink's count covers its whole run; the rate over the window is what matters.
    rate = frames_total / (seconds + 4 - 0.0)
    frames = rate * wall
    for p in [mon, sim]:
        if p is not None and p.poll() is None:
            p.send_signal(signal.SIGTERM)
            p.wait(timeout=15)
    if tmux_sock:
        subprocess.run(["tmux", "-L", tmux_sock, "kill-server"], capture_output=True)
    return {
        "speedup": speedup, "wall_s": wall, "frames_per_s": rate,
        "monitor_cpu_s": m1 - m0, "pymavlink_cpu_s": d1 - d0, "uavsim_cpu_s": s1 - s0, "frames": frames,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--speedup", default="1,10")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--screen", action="store_true", help="the monitor draws its dashboard (in tmux) instead of plain lines")
    a = ap.parse_args()
    binary = TARGET / "release" / "morphwing"
    if not binary.exists():
        sys.exit(f"{binary} is missing: cargo build --release --workspace --all-targets")
    print(f"CPU: {cpu_model()}, {os.cpu_count()} cores, load average {os.getloadavg()}")
    print(f"monitor mode: {'screen (tmux, 10 Hz)' if a.screen else 'plain'}")
    print(f"{'speedup':>7} {'frames/s':>9} {'monitor %CPU':>12} {'us/frame':>9} {'pymavlink %CPU':>14} {'us/frame':>9} {'ratio':>6}")
    for s in [float(x) for x in a.speedup.split(",")]:
        r = run(binary, s, a.seconds, a.screen)
        mon_pct = 100 * r["monitor_cpu_s"] / r["wall_s"]
        dec_pct = 100 * r["pymavlink_cpu_s"] / r["wall_s"]
        f = max(r["frames"], 1.0)
        ratio = r["monitor_cpu_s"] / r["pymavlink_cpu_s"] if r["pymavlink_cpu_s"] > 0 else float("nan")
        print(f"{s:>7.0f} {r['frames_per_s']:>9.0f} {mon_pct:>12.1f} {1e6 * r['monitor_cpu_s'] / f:>9.1f} "
              f"{dec_pct:>14.1f} {1e6 * r['pymavlink_cpu_s'] / f:>9.1f} {ratio:>6.2f}")


if __name__ == "__main__":
    main()

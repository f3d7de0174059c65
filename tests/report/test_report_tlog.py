"""`morphwing report` on the real ArduPilot tlog of the shared fixtures, against pymavlink
decoding the same file itself: load-factor extremes equal to n = -zacc/1000 of its RAW_IMU
frames (ArduPilot RAW_IMU accelerations are milli-g, FRD), the vehicle type and autopilot of its
HEARTBEATs, and the link statistics (frames, sequence losses, CRC errors) counted as MAVProxy
does; and the report files written with --out / --plots."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest
from report_helpers import report


@pytest.fixture(scope="module")
def tlog(fixtures_dir):
    p = fixtures_dir / "tlog" / "uavlogviewer_vtol.tlog"
    if not p.is_file():
        pytest.fail(f"fixture missing: {p}")
    return p


@pytest.fixture(scope="module")
def pymav(tlog):
    """What pymavlink decodes: RAW_IMU n values after the first HEARTBEAT of the vehicle (before
    it the autopilot, and so the unit of RAW_IMU, is unknown; MAVROS and our bridge publish no
    acceleration then), the last HEARTBEAT, and MAVProxy's per-(sysid, compid) loss count."""
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(str(tlog), robust_parsing=True)
    raw_n = []
    hb = None
    frames = 0
    last_seq = {}
    lost = 0
    bad = 0
    while True:
        msg = m.recv_match()
        if msg is None:
            break
        t = msg.get_type()
        if t == "BAD_DATA":
            bad += 1
            continue
        frames += 1
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if src != (ord("3"), ord("D")):
            s = msg.get_seq()
            if src in last_seq:
                lost += (s - last_seq[src] - 1) % 256
            last_seq[src] = s
        if t == "HEARTBEAT" and src == (1, 1):
            hb = msg
        if t == "RAW_IMU" and hb is not None:
            raw_n.append(-msg.zacc / 1000.0)
    return {"raw_n": raw_n, "hb": hb, "frames": frames, "lost": lost, "bad": bad}


def test_load_factor_extremes_equal_pymavlink_raw_imu(tlog, pymav, morphwing_bin):
    obj, err, rc = report(morphwing_bin, tlog)
    assert rc == 0, err
    assert obj["samples"] > 500
    assert obj["n_max"] == pytest.approx(max(pymav["raw_n"]), abs=1e-9)
    assert obj["n_min"] == pytest.approx(min(pymav["raw_n"]), abs=1e-9)
    for k in ["samples", "duration_s", "n_max", "n_min", "t_n_max_s", "t_n_min_s", "limits",
              "events", "min_margin_of_safety"]:
        assert k in obj, k
    assert obj["duration_s"] > 60
    assert obj["limits"]["load_factor"]["limit_positive_g"] == 2.5


def test_vehicle_and_link_statistics(tlog, pymav, morphwing_bin):
    obj, err, rc = report(morphwing_bin, tlog)
    assert rc == 0, err
    hb = pymav["hb"]
    v = obj["vehicle"]
    assert (v["vehicle_type"], v["autopilot"]) == (hb.type, hb.autopilot)
    assert v["vehicle_type_name"] == "FIXED_WING" and v["autopilot_name"] == "ARDUPILOTMEGA"
    link = obj["link"]
    assert link["source"] == "tlog"
    assert link["frames_received"] == pymav["frames"]
    assert link["frames_lost"] == pymav["lost"]
    assert link["crc_errors"] == 0 and pymav["bad"] == 0


def test_report_files(tlog, morphwing_bin, tmp_path):
    out = tmp_path / "rep"
    plots = tmp_path / "plots"
    obj, err, rc = report(morphwing_bin, tlog, "--out", out, "--plots", plots)
    assert rc == 0, err
    j = json.loads((out / "report.json").read_text())
    assert j["samples"] == obj["samples"] and j["n_max"] == obj["n_max"]
    md = (out / "report.md").read_text()
    for s in ["# Flight-test report", "## Summary", "## Structural loads", "## Vehicle", "## Link health",
              "FIXED_WING", "../plots/load_factor.svg", "../plots/vn_diagram.svg"]:
        assert s in md, s
    for f in ["load_factor.svg", "vn_diagram.svg"]:
        root = ET.parse(plots / f).getroot()
        assert root.tag.endswith("svg"), f
    assert not (out / "load_factor.svg").exists()


def test_text_summary(tlog, morphwing_bin):
    import subprocess

    r = subprocess.run([str(morphwing_bin), "report", str(tlog)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for s in ["Loads:", "n_z max", "margins of safety", "Link:", "Vehicle: FIXED_WING / ARDUPILOTMEGA"]:
        assert s in r.stdout, (s, r.stdout)


def test_limits_file_and_filter(tlog, morphwing_bin, tmp_path):
    lim = tmp_path / "limits.yaml"
    lim.write_text("load_factor:\n  limit_positive_g: 1.5\n")
    obj, err, rc = report(morphwing_bin, tlog, "--limits", lim, "--filter", "lowpass:2")
    assert rc == 0, err
    assert obj["limits"]["load_factor"]["limit_positive_g"] == 1.5
    assert obj["filter"] == "lowpass:2"
    assert obj["events_by_kind"]["LIMIT_EXCEEDED"] >= 1
    bad = tmp_path / "bad.yaml"
    bad.write_text("load_factor:\n  limit_positive_gg: 1.5\n")
    obj, err, rc = report(morphwing_bin, tlog, "--limits", bad)
    assert rc == 1 and obj is None and "bad.yaml" in err and "limit_positive_gg" in err, err

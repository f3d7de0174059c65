"""The loads library through its command-line tool, against independent references:
scipy's ODE integrator for the low-pass filter on uneven samples, scipy quadrature for the moving
average, pymavlink for a real ArduPilot tlog (RAW_IMU milli-g, FRD), and Python's XML parser for
the SVG plots.

Run: . tests/setup-env.sh && pytest tests/loads
"""

import json
import math
import os
import pathlib
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

REPO = pathlib.Path(__file__).resolve().parents[2]
FIXTURES = REPO.parent / "shared" / "fixtures"
TLOG = FIXTURES / "tlog" / "uavlogviewer_vtol.tlog"


@pytest.fixture(scope="session")
def loads_bin():
    """Built with the workspace in release (conftest.built), as every test binary."""
    from conftest import built

    return built("morphwing_loads", bin="morphwing-loads")


def run(exe, *args, check=True):
    p = subprocess.run([exe, *map(str, args)], capture_output=True, text=True)
    if check:
        assert p.returncode == 0, f"{args}: exit {p.returncode}\n{p.stderr}"
    return p


def write_csv(path, header, rows):
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join("" if v is None else repr(v) for v in r) + "\n")


def read_eval(text):
    lines = text.strip().splitlines()
    cols = lines[0].split(",")
    out = {c: [] for c in cols}
    for line in lines[1:]:
        for c, v in zip(cols, line.split(",")):
            out[c].append(v)
    return out


def uneven_signal(seed, n, with_gap):
    rng = np.random.default_rng(seed)
    dt = rng.uniform(0.001, 0.05, n)
    if with_gap:
        dt[n // 2] = 0.8  # a telemetry drop-out longer than monitor.filter_max_gap_s (0.5 s)
    t = np.concatenate([[0.0], np.cumsum(dt[:-1])])
    x = 1.0 + 0.8 * np.sin(2.1 * t) + np.where((t > 3.0) & (t < 4.0), 1.7, 0.0)
    x += rng.normal(0.0, 0.05, n)
    return t, x


def test_lowpass_matches_scipy_on_uneven_samples(loads_bin, tmp_path):
    """tau y' = x(t) - y, x linear between samples, integrated by scipy (RK45, tight
    tolerances), restarted on the first sample after a gap longer than 0.5 s."""
    t, x = uneven_signal(1, 600, with_gap=True)
    csv = tmp_path / "in.csv"
    write_csv(csv, ["t_s", "n_z"], zip(t.tolist(), x.tolist()))
    p = run(loads_bin, "evaluate", csv, "--filter", "lowpass:3")
    got = np.array(read_eval(p.stdout)["n_z"], dtype=float)
    raw = np.array(read_eval(p.stdout)["n_z_raw"], dtype=float)
    np.testing.assert_array_equal(raw, x)

    tau = 1.0 / (2.0 * math.pi * 3.0)
    gap = int(np.argmax(np.diff(t) > 0.5)) + 1
    want = np.empty_like(x)
    for lo, hi in [(0, gap), (gap, len(t))]:
        ts, xs = t[lo:hi], x[lo:hi]
        sol = solve_ivp(
            lambda tt, y: (np.interp(tt, ts, xs) - y) / tau,
            (ts[0], ts[-1]), [xs[0]], t_eval=ts, rtol=1e-10, atol=1e-12, max_step=0.002,
        )
        assert sol.success
        want[lo:hi] = sol.y[0]
    assert got[gap] == x[gap], "the filter must restart after the gap"
    err = np.max(np.abs(got - want))
    assert err < 1e-6, f"max |rust - scipy| = {err}"
    # And the filter really filters: far from the raw noisy signal.
    assert np.max(np.abs(got - x)) > 0.1


def test_moving_average_matches_scipy_quadrature(loads_bin, tmp_path):
    t, x = uneven_signal(2, 300, with_gap=False)
    csv = tmp_path / "in.csv"
    write_csv(csv, ["t_s", "n_z"], zip(t.tolist(), x.tolist()))
    p = run(loads_bin, "evaluate", csv, "--filter", "moving-average:0.2")
    got = np.array(read_eval(p.stdout)["n_z"], dtype=float)
    for i in range(5, len(t), 7):
        a = max(t[0], t[i] - 0.2)
        brk = t[(t > a) & (t < t[i])]
        val, _ = quad(lambda tt: np.interp(tt, t, x), a, t[i], points=brk, limit=200,
                      epsabs=1e-12, epsrel=1e-12)
        want = val / (t[i] - a)
        assert abs(got[i] - want) < 1e-9, (i, got[i], want)


def tlog_rows():
    """(time_usec, zacc mG, latest VFR_HUD airspeed) of every RAW_IMU frame, via pymavlink."""
    if not TLOG.exists():
        pytest.fail(f"fixture missing: {TLOG} (the shared fixtures must be at <repo>/../shared)")
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(str(TLOG))
    rows, airspeed = [], None
    while True:
        msg = m.recv_match(type=["RAW_IMU", "VFR_HUD"])
        if msg is None:
            break
        if msg.get_type() == "VFR_HUD":
            airspeed = float(msg.airspeed)
        else:
            rows.append((msg.time_usec, msg.zacc, airspeed))
    return rows


def reference_episodes(ts, ns, threshold):
    """Episodes beyond `threshold` (strict): first sample beyond .. first sample back within."""
    beyond = (ns > threshold) if threshold > 0 else (ns < threshold)
    out, start = [], None
    for i, b in enumerate(beyond):
        if b and start is None:
            start = i
        elif not b and start is not None:
            seg = ns[start:i]
            k = start + int(np.argmax(np.abs(seg)))
            out.append((ts[start], ts[i], ns[k], ts[k]))
            start = None
    if start is not None:
        seg = ns[start:]
        k = start + int(np.argmax(np.abs(seg)))
        out.append((ts[start], ts[-1], ns[k], ts[k]))
    return out


def test_real_tlog_raw_imu_matches_pymavlink(loads_bin, tmp_path):
    rows = tlog_rows()
    assert len(rows) > 500
    csv = tmp_path / "tlog.csv"
    write_csv(csv, ["t_s", "zacc_mg", "airspeed_mps"],
              [(us / 1e6, z, a) for us, z, a in rows])
    limits = tmp_path / "limits.yaml"
    # Tighter limits than the paper's, so this ordinary flight has episodes to compare.
    limits.write_text("load_factor:\n  limit_positive_g: 1.5\n  limit_negative_g: -0.15\n")

    # The tlog holds a RAW_IMU frame older than its predecessor (buffered frames at the start):
    # without --skip-bad-lines the tool stops there, names the line, and still reports.
    p = run(loads_bin, "report", csv, "--limits", limits, "--json", check=False)
    assert p.returncode == 2
    assert "time goes backwards" in p.stderr and f"{csv}:" in p.stderr, p.stderr
    partial = json.loads(p.stdout)
    assert partial["samples"] >= 1

    p = run(loads_bin, "report", csv, "--limits", limits, "--json", "--skip-bad-lines")
    assert "skipped 1 bad line" in p.stderr, p.stderr
    rep = json.loads(p.stdout)

    # Reference: n_z = -zacc / 1000 (FRD milli-g), samples earlier than the last kept dropped.
    ts, ns, last = [], [], -math.inf
    for us, z, _ in rows:
        t = us / 1e6
        if t < last:
            continue
        last = t
        ts.append(t)
        ns.append(-z / 1000.0)
    ts, ns = np.array(ts), np.array(ns)
    assert rep["samples"] == len(ts)
    assert rep["n_max"] == ns.max() and rep["t_n_max_s"] == ts[np.argmax(ns)]
    assert rep["n_min"] == ns.min() and rep["t_n_min_s"] == ts[np.argmin(ns)]
    assert abs(rep["duration_s"] - (ts[-1] - ts[0])) < 1e-9
    assert ns.max() > 1.5 and ns.min() < -0.15, "the fixture should exceed the test limits"

    by_kind = {}
    for e in rep["events"]:
        by_kind.setdefault((e["kind"], e["limit_g"] > 0), []).append(
            (e["start_s"], e["end_s"], e["peak_n_z"], e["peak_time_s"]))
    for kind, thr in [("LIMIT_EXCEEDED", 1.5), ("WARNING", 1.35), ("LIMIT_EXCEEDED", -0.15),
                      ("WARNING", -0.135), ("ULTIMATE_EXCEEDED", 2.25)]:
        want = reference_episodes(ts, ns, thr)
        got = sorted(by_kind.get((kind, thr > 0), []))
        assert got == want, (kind, thr, got, want)
    assert rep["events_by_kind"]["CRITICAL"] == 0
    # Airspeed was attached (VFR_HUD), so the flight points are on the V-n diagram.
    assert rep["samples_with_airspeed"] > 700
    assert rep["airspeed_max"]["value"] == max(a for *_, a in rows if a is not None)
    # Margins by the formulas of the LoadFactor message, per sample, independently.
    nz = ns[ns != 0.0]
    load = np.where(nz > 0, 1.5 / nz, -0.15 / nz) - 1
    n_ref = 1.9  # limits.yaml: the FSI case's own load factor
    skeleton = 60e6 / (10.356e6 * np.abs(nz) / n_ref * 1.5) - 1
    skin = 2e-3 / (1.47e-3 * np.abs(nz) / n_ref) - 1
    want = np.minimum(np.minimum(load, skeleton), skin)
    assert abs(rep["min_margin_of_safety"] - want.min()) < 1e-12
    assert abs(rep["max_skin_deflection_m"] - 1.47e-3 * np.abs(ns).max() / n_ref) < 1e-15


def test_report_files_and_svg_are_wellformed(loads_bin, tmp_path):
    t = np.arange(0, 20, 0.02)
    n = 1 + 2.0 * np.exp(-((t - 8) / 0.4) ** 2) - 2.3 * np.exp(-((t - 14) / 0.3) ** 2)
    v = 17 + 3 * np.sin(t / 3)
    csv = tmp_path / "p.csv"
    write_csv(csv, ["t_s", "n_z", "airspeed_mps"], zip(t.tolist(), n.tolist(), v.tolist()))
    out = tmp_path / "out"
    run(loads_bin, "report", csv, "--out", out)
    rep = json.loads((out / "report.json").read_text())
    assert rep["samples"] == len(t)
    md = (out / "report.md").read_text()
    assert "## Structural loads" in md and "LIMIT_EXCEEDED" in md
    for name, must in [("load_factor.svg", ["limit +2.50 / -1.00 g", "n_z [g]"]),
                       ("vn_diagram.svg", ["V_A 15.8", "V_D 29.6", "equivalent airspeed [m/s]"])]:
        root = ET.parse(out / name).getroot()
        assert root.tag.endswith("svg")
        texts = [el.text or "" for el in root.iter() if el.tag.endswith("text")]
        for m in must:
            assert any(m in x for x in texts), (name, m)


def test_check_profile_exit_status(loads_bin, tmp_path):
    t = np.arange(0, 30, 0.02)

    def bump(t0, pk):
        x = (t - t0) / 2.0
        return np.where((x >= 0) & (x <= 1), (pk - 1) * 0.5 * (1 - np.cos(2 * np.pi * x)), 0.0)

    def profile(pos, neg):
        n = 1 + bump(8, pos) + bump(18, neg)
        csv = tmp_path / f"p{pos}{neg}.csv"
        write_csv(csv, ["t_s", "n_z"], zip(t.tolist(), n.tolist()))
        return csv

    ok = run(loads_bin, "check", profile(2.5, -1.0), "--reach-limits", "--tolerance", "0.01")
    assert "profile check passed" in ok.stdout
    short = run(loads_bin, "check", profile(2.2, -1.0), "--reach-limits", check=False)
    assert short.returncode == 1 and "does not reach the positive limit" in short.stdout
    over = profile(3.2, -1.0)
    found = run(loads_bin, "check", over, "--expect", "LIMIT_EXCEEDED:3.2", "--tolerance", "0.01")
    assert "found: LIMIT_EXCEEDED" in found.stdout
    miss = run(loads_bin, "check", over, "--expect", "ULTIMATE_EXCEEDED:3.2", check=False)
    assert miss.returncode == 1


def test_bad_limits_yaml_names_file_line_and_field(loads_bin, tmp_path):
    bad = tmp_path / "limits.yaml"
    bad.write_text("load_factor:\n  limit_positive_g: 2.5\n  factor_of_safety: 0.8\n")
    csv = tmp_path / "p.csv"
    write_csv(csv, ["t_s", "n_z"], [(0.0, 1.0)])
    p = run(loads_bin, "report", csv, "--limits", bad, check=False)
    assert p.returncode == 2
    assert f"{bad}:3" in p.stderr and "load_factor.factor_of_safety" in p.stderr, p.stderr
    bad.write_text("aircraft:\n  mass_kg: heavy\n")
    p = run(loads_bin, "limits", "--check", bad, check=False)
    assert p.returncode == 2 and f"{bad}:2" in p.stderr and "aircraft.mass_kg" in p.stderr
    shipped = run(loads_bin, "limits").stdout
    assert "Paper sect. 5" in shipped and "limit_positive_g: 2.5" in shipped


def test_bad_csv_line_is_named_and_accepted_data_kept(loads_bin, tmp_path):
    csv = tmp_path / "p.csv"
    csv.write_text("t_s,n_z\n0.0,1.0\n0.1,2.8\n0.2,1.0\n0.3,oops\n0.4,1.0\n")
    p = run(loads_bin, "report", csv, "--json", check=False)
    assert p.returncode == 2
    assert f"{csv}:5 (byte 32): column `n_z`: `oops` is not a number" in p.stderr, p.stderr
    rep = json.loads(p.stdout)
    assert rep["samples"] == 3 and rep["n_max"] == 2.8
    assert rep["events_by_kind"]["LIMIT_EXCEEDED"] == 1

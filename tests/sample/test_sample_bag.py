"""The sample flight-test bag in bags/ (made by the stack: `morphwing launch
launch-configs/flight_test_sim.yaml`, see bags/README.md) and its report.

- it is under 2 MB;
- our reader (`morphwing info --json`) and the independent readers (Python `mcap` +
  `mcap-ros2-support`, `rosbags`) read every message, and their counts per topic equal
  metadata.yaml's;
- regenerating the report (`morphwing report`) gives the same figures as the committed
  report.json: loads extremes and their times, margins, events, deployment, link statistics;
- the figures are those of the flight test: +2.5 g and -1 g reached within 0.05 g, nothing
  exceeded, every unit locked."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from conftest import REPO, require_env

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "recorder"))
from rec_helpers import read_mcap, read_rosbags  # noqa: E402

BAG = REPO / "bags" / "sample_flight_test"
REPORT = BAG / "report" / "report.json"


def _bag() -> Path:
    if not (BAG / "metadata.yaml").is_file():
        pytest.fail(f"the sample bag is missing: {BAG} (bags/README.md says how it is made)")
    return BAG


def _counts_from_metadata(bag: Path) -> dict[str, int]:
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}


def test_sample_bag_is_small():
    bag = _bag()
    size = sum(f.stat().st_size for f in bag.iterdir() if f.is_file())
    assert size < 2 * 1024 * 1024, f"{bag}: {size} bytes, the sample bag must stay under 2 MB"
    report = sum(f.stat().st_size for f in (bag / "report").iterdir() if f.is_file())
    assert report < 1024 * 1024, f"{bag}/report: {report} bytes"


def test_sample_bag_reads_with_ours_and_the_independent_readers(morphwing_bin):
    require_env()
    bag = _bag()
    meta = _counts_from_metadata(bag)
    assert sum(meta.values()) > 1000, meta

    r = subprocess.run([str(morphwing_bin), "info", str(bag), "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    ours = {t["name"]: t["message_count"] for t in info["topics"]}
    assert ours == meta

    by_mcap: dict[str, int] = {}
    for topic, *_ in read_mcap(bag):
        by_mcap[topic] = by_mcap.get(topic, 0) + 1
    assert by_mcap == {k: v for k, v in meta.items() if v}

    by_rosbags: dict[str, int] = {}
    for topic, *_ in read_rosbags(bag):
        by_rosbags[topic] = by_rosbags.get(topic, 0) + 1
    assert by_rosbags == by_mcap

    for t in ("/uav/imu/data", "/uav/mavlink/from", "/wing/deployment_state", "/wing/lock_status",
              "/loads/load_factor", "/uav/link", "/wing/release"):
        assert by_mcap.get(t, 0) > 0, f"{t} missing from the sample bag: {sorted(by_mcap)}"


def _same(a, b, path="report"):
    if isinstance(a, float) or isinstance(b, float):
        if a is None or b is None:
            assert a == b, path
            return
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12), f"{path}: {a} != {b}"
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), f"{path}: {sorted(a)} != {sorted(b)}"
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), f"{path}: {len(a)} != {len(b)} entries"
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{path}[{i}]")
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def test_regenerated_report_has_the_same_figures(morphwing_bin, tmp_path):
    bag = _bag()
    assert REPORT.is_file(), f"the sample bag's report is missing: {REPORT}"
    committed = json.loads(REPORT.read_text())
    r = subprocess.run([str(morphwing_bin), "report", str(bag), "--json", "--plots", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    fresh = json.loads(r.stdout)
    # Where things were written differs; every figure must not.
    for rep in (committed, fresh):
        rep.pop("files", None)
        rep.get("source", {}).pop("path", None)
        rep.get("source", {}).pop("files", None)
    _same(fresh, committed)
    assert any(tmp_path.glob("*.svg")), "no plots regenerated"

    # The flight test's figures (issue: +2.5 g pull-up, -1 g push-over, nothing exceeded, all locked).
    assert abs(fresh["n_max"] - 2.5) < 0.05, fresh["n_max"]
    assert abs(fresh["n_min"] + 1.0) < 0.05, fresh["n_min"]
    assert not [e for e in fresh["events"] if e["kind"] in ("LIMIT_EXCEEDED", "ULTIMATE_EXCEEDED", "CRITICAL")], fresh["events"]
    units = fresh["deployment"]["units"]
    assert len(units) == 5 and all(u["lock_state"] == "LOCKED" for u in units), units
    assert fresh["link"]["frames_received"] > 0

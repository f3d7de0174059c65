"""Helpers of the morphwing_mavlink pytest suite: the Rust example `mavlink_tool` and
pymavlink as the independent MAVLink peer."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess

import pytest

from conftest import built, require_env


def tool() -> pathlib.Path:
    """The mavlink_tool example, built on first use (the test fails if the build fails)."""
    override = os.environ.get("MORPHWING_MAVLINK_TOOL")
    if override:
        p = pathlib.Path(override)
        if not p.is_file():
            pytest.fail(f"MORPHWING_MAVLINK_TOOL={override} does not exist")
        return p
    return built("morphwing_mavlink", example="mavlink_tool")


def run(*args, check: bool = True) -> list[dict]:
    """Runs mavlink_tool and returns its JSON lines."""
    r = subprocess.run([str(tool()), *map(str, args)], capture_output=True, text=True, timeout=300)
    if check and r.returncode != 0:
        pytest.fail(f"mavlink_tool {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr[-3000:]}")
    return [json.loads(line) for line in r.stdout.splitlines() if line.strip()], r.stderr


def mav(sysid: int = 1, compid: int = 1):
    """A pymavlink encoder (ardupilotmega dialect, MAVLink 2; pass force_mavlink1=True to a
    *_send call for MAVLink 1) writing into a byte buffer."""
    require_env()
    from pymavlink.dialects.v20 import ardupilotmega as m2

    class Buf:
        def __init__(self):
            self.data = bytearray()

        def write(self, b):
            self.data += b

    buf = Buf()
    m = m2.MAVLink(buf, srcSystem=sysid, srcComponent=compid)
    return m, buf, m2

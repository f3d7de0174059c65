"""Shared pytest fixtures of the morphwing test suite.

Run through tests/run-all.sh (or after `. tests/setup-env.sh`): the tests need the ROS 2 Jazzy
venv (rclpy on Fast DDS, the message packages, pymavlink, mcap, rosbags) and the colcon-built
morphwing_msgs. Anything missing makes the tests fail with a message saying what is missing.
"""

from __future__ import annotations

import fcntl
import os
import pathlib
import subprocess
import sys
import tempfile

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent
FIXTURES = REPO.parent / "shared" / "fixtures"
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
PROFILE = os.environ.get("MORPHWING_PROFILE", "release")

# Domain ids for tests: the same range and lock files as morphwing_ros::testing::claim_domain.
_TEST_DOMAINS = range(100, 233)
_held_domain_locks = []


def claim_domain() -> int:
    """Claims a ROS domain id no other test process holds (until this process exits)."""
    start = os.getpid() % len(_TEST_DOMAINS)
    for k in range(len(_TEST_DOMAINS)):
        dom = _TEST_DOMAINS[(start + k) % len(_TEST_DOMAINS)]
        path = pathlib.Path(tempfile.gettempdir()) / f"morphwing-ros-domain-{dom}.lock"
        f = open(path, "a+")
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _held_domain_locks.append(f)
        return dom
    raise RuntimeError("no free ROS domain id for the test")


@pytest.fixture
def domain_id(monkeypatch) -> int:
    """A ROS domain id of this test's own, also exported as ROS_DOMAIN_ID for child processes."""
    dom = claim_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(dom))
    return dom


@pytest.fixture(scope="session")
def fixtures_dir() -> pathlib.Path:
    """../shared/fixtures, where the fixtures written by other projects live."""
    if not FIXTURES.is_dir():
        pytest.fail(
            f"the shared fixtures are missing: expected them in {FIXTURES} "
            "(../shared/fixtures next to the repository)"
        )
    return FIXTURES


def require_env() -> None:
    if not os.environ.get("MORPHWING_VENV"):
        pytest.fail(
            "MORPHWING_VENV is not set: run the tests through tests/run-all.sh, "
            "or `. tests/setup-env.sh` first"
        )


_workspace_built = False


def cargo_build(package: str, *, example: str | None = None, bin: str | None = None) -> pathlib.Path:
    """Builds (if needed) and returns the path of a binary or example of the workspace.

    It builds the whole workspace with every target, exactly as tests/run-all.sh does, once per
    session: a per-package build (`-p`) unifies dependency features differently and would rebuild
    shared crates (and the next workspace build would rebuild them again)."""
    global _workspace_built
    if not _workspace_built:
        args = ["cargo", "build", "--quiet", "--workspace", "--all-targets"]
        if PROFILE == "release":
            args.append("--release")
        r = subprocess.run(args, cwd=REPO, capture_output=True, text=True)
        if r.returncode != 0:
            pytest.fail(f"cargo build of the workspace failed:\n{r.stderr[-4000:]}")
        _workspace_built = True
    d = TARGET / PROFILE
    path = d / "examples" / example if example else d / (bin or package)
    if not path.is_file():
        pytest.fail(f"{path} was not built (package {package})")
    return path


_built: dict[tuple, pathlib.Path] = {}


def built(package: str, *, example: str | None = None, bin: str | None = None) -> pathlib.Path:
    key = (package, example, bin)
    if key not in _built:
        _built[key] = cargo_build(package, example=example, bin=bin)
    return _built[key]


@pytest.fixture(scope="session")
def morphwing_bin() -> pathlib.Path:
    """The `morphwing` binary."""
    return built("morphwing", bin="morphwing")


@pytest.fixture
def rclpy_node(domain_id):
    """A factory of rclpy nodes on this test's domain, on a context of their own (shut down
    afterwards), with an executor spinning in a background thread."""
    require_env()
    import threading

    import rclpy
    from rclpy.executors import MultiThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    executor = MultiThreadedExecutor(context=ctx)
    nodes = []

    def make(name: str, namespace: str = ""):
        n = rclpy.create_node(name, namespace=namespace, context=ctx)
        executor.add_node(n)
        nodes.append(n)
        return n

    t = threading.Thread(target=executor.spin, daemon=True)
    t.start()
    yield make
    executor.shutdown(timeout_sec=2)
    for n in nodes:
        n.destroy_node()
    rclpy.shutdown(context=ctx)


def wait_until(pred, timeout: float, what: str, interval: float = 0.02):
    """Polls `pred` until it is true; fails the test naming `what` after `timeout` seconds."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(interval)
    pytest.fail(f"timed out after {timeout} s waiting for {what}")


sys.path.insert(0, str(REPO / "tests"))

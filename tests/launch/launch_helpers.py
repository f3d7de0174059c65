"""Running `morphwing launch` from the tests: a launcher process whose output lines are collected
with their arrival times, and small YAML configurations written to the test's tmp_path."""

from __future__ import annotations

import os
import pathlib
import re
import signal
import subprocess
import threading
import time

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent.parent
CONFIGS = REPO / "launch-configs"


class Launch:
    """A running `morphwing launch`, in a session of its own (so that signals the test sends go
    to the launcher only, as a terminal's Ctrl-C would reach it as the foreground process)."""

    def __init__(self, binary: pathlib.Path, config: pathlib.Path, *args: str, env: dict | None = None):
        e = dict(os.environ)
        if env:
            e.update(env)
        self.cmd = [str(binary), "launch", str(config), *args]
        self.proc = subprocess.Popen(
            self.cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            env=e,
            start_new_session=True,
        )
        self.lines: list[tuple[float, str]] = []
        self.err_lines: list[str] = []
        self._lock = threading.Lock()
        self._t = threading.Thread(target=self._read, args=(self.proc.stdout, True), daemon=True)
        self._t.start()
        self._te = threading.Thread(target=self._read, args=(self.proc.stderr, False), daemon=True)
        self._te.start()

    def _read(self, stream, is_out):
        for raw in iter(stream.readline, b""):
            line = raw.decode("utf-8", errors="replace").rstrip("\n")
            with self._lock:
                if is_out:
                    self.lines.append((time.monotonic(), line))
                else:
                    self.err_lines.append(line)

    def text(self) -> str:
        with self._lock:
            return "\n".join(l for _, l in self.lines) + "\n--- stderr:\n" + "\n".join(self.err_lines)

    def out(self) -> list[str]:
        with self._lock:
            return [l for _, l in self.lines]

    def find(self, pattern: str) -> list[tuple[int, float, str]]:
        """Output lines matching `pattern` (regex): (index, arrival time, line)."""
        rx = re.compile(pattern)
        with self._lock:
            return [(i, t, l) for i, (t, l) in enumerate(self.lines) if rx.search(l)]

    def first(self, pattern: str) -> tuple[int, float, str]:
        hits = self.find(pattern)
        assert hits, f"no output line matches {pattern!r}:\n{self.text()}"
        return hits[0]

    def wait_for(self, pattern: str, timeout: float = 60.0) -> tuple[int, float, str]:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            hits = self.find(pattern)
            if hits:
                return hits[0]
            if self.proc.poll() is not None:
                time.sleep(0.2)
                hits = self.find(pattern)
                if hits:
                    return hits[0]
                pytest.fail(f"the launcher exited ({self.proc.returncode}) before printing {pattern!r}:\n{self.text()}")
            time.sleep(0.02)
        pytest.fail(f"timed out after {timeout} s waiting for {pattern!r}:\n{self.text()}")

    def signal(self, sig=signal.SIGINT):
        self.proc.send_signal(sig)

    def wait(self, timeout: float = 60.0) -> int:
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f"the launcher did not end within {timeout} s:\n{self.text()}")
        self._t.join(timeout=5)
        self._te.join(timeout=5)
        return rc

    def kill(self):
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait(timeout=10)


@pytest.fixture
def launch(morphwing_bin):
    """A factory of launches of the morphwing binary; every launcher still running at the end of
    the test is killed (with its process group)."""
    started: list[Launch] = []

    def start(config, *args, env=None) -> Launch:
        l = Launch(morphwing_bin, config, *args, env=env)
        started.append(l)
        return l

    yield start
    for l in started:
        l.kill()


def write_config(tmp_path: pathlib.Path, text: str, name: str = "test.yaml") -> pathlib.Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def run(binary, *args, timeout=60, env=None) -> subprocess.CompletedProcess:
    e = dict(os.environ)
    if env:
        e.update(env)
    return subprocess.run([str(binary), *args], capture_output=True, text=True, timeout=timeout, env=e)

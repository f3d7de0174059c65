"""Keyboard controls of `morphwing play` in a real terminal (tmux): RIGHT steps one message while
paused, SPACE resumes and pauses, UP raises the rate, Ctrl-C stops; the terminal mode is the
same afterwards."""

from __future__ import annotations

import os
import shutil
import subprocess
import time

import pytest

from conftest import wait_until
from player_helpers import Collector, delivered, rate_bag


def tmux(*args):
    return subprocess.run(["tmux", "-L", f"mwplayer{os.getpid()}", *args], capture_output=True,
                          text=True, timeout=10)


def test_keys_in_tmux(morphwing_bin, tmp_path, rclpy_node, domain_id):
    if shutil.which("tmux") is None:
        pytest.fail("tmux is needed for the keyboard test (apt-get install tmux)")
    rec = rate_bag(tmp_path / "b", 100, 30.0, topic="/c")
    node = rclpy_node("keyboard_test")
    col = Collector(node, "/c")
    err = tmp_path / "err.log"
    script = tmp_path / "run.sh"
    script.write_text(
        "#!/bin/sh\n"
        # Ctrl-C signals the whole foreground process group, this script too: without a trap a
        # non-interactive sh (dash) exits on it even when the player handles it and exits 0, and
        # rc.txt/after.txt would never be written. (A trap with a command, not '', so that the
        # player does not inherit SIGINT as ignored.)
        "trap true INT\n"
        f"export ROS_DOMAIN_ID={domain_id}\n"
        f"stty -a > {tmp_path}/before.txt\n"
        f"{morphwing_bin} play {tmp_path / 'b'} --start-paused --wait-for-subscribers 1 "
        f"--stats {tmp_path}/stats.json 2> {err}\n"
        f"echo $? > {tmp_path}/rc.txt\n"
        f"stty -a > {tmp_path}/after.txt\n"
        "sleep 60\n")
    r = tmux("new-session", "-d", "-s", "play", "-x", "160", "-y", "40", f"sh {script}")
    assert r.returncode == 0, r.stderr
    try:
        def log():
            return err.read_text() if err.exists() else ""

        wait_until(lambda: "keys:" in log() and "matched" in log(), 20, "the player waiting for keys")
        time.sleep(0.5)
        assert len(col) == 0, "published while paused"
        tmux("send-keys", "-t", "play", "Right")
        tmux("send-keys", "-t", "play", "Right")
        wait_until(lambda: len(col) >= 2, 5, "two stepped messages")
        time.sleep(0.3)
        assert col.data() == [delivered(d) for _, d in rec[:2]]
        tmux("send-keys", "-t", "play", "Space")
        wait_until(lambda: len(col) >= 40, 5, "playing after SPACE")
        for _ in range(3):
            tmux("send-keys", "-t", "play", "Up")
        wait_until(lambda: "rate 1.331" in log(), 5, "the rate raised three times by 1.1")
        tmux("send-keys", "-t", "play", "Space")
        wait_until(lambda: "paused at bag time" in log().split("rate 1.331")[-1], 5, "paused")
        time.sleep(0.2)
        n = len(col)
        time.sleep(0.5)
        assert len(col) == n, "published after the second SPACE"
        assert col.data() == [delivered(d) for _, d in rec[:n]]
        tmux("send-keys", "-t", "play", "C-c")
        wait_until(lambda: (tmp_path / "after.txt").exists(), 10, "the player to stop on Ctrl-C")
        time.sleep(0.2)
        assert (tmp_path / "rc.txt").read_text().strip() == "0", log()[-2000:]
        assert (tmp_path / "before.txt").read_text() == (tmp_path / "after.txt").read_text(), \
            "the terminal mode was not restored"
        assert "panicked" not in log()
    finally:
        tmux("kill-server")

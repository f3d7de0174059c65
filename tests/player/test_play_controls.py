"""Playback controls of `morphwing play`, seen from rclpy: the services pause / resume /
play_next / set_rate / seek, --loop re-sending latched topics, --clock driving a use_sim_time
node, --topics / --regex / --exclude / --remap, --start-offset / --playback-duration / --delay."""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import numpy as np
import pytest

from conftest import require_env, wait_until
from player_helpers import (Collector, delivered, Subscriber, play, qos_yaml, rate_bag, start_play,
                            string_cdr, write_bag)

T0 = 1_700_000_000_000_000_000


def call(node, srv_type, name, request, timeout=10.0, clients=None):
    """Calls service `name`; with a dict `clients`, reuses the client made for `name` before
    (a fresh client's first request may wait for Fast DDS's 3 s heartbeat: README,
    Troubleshooting; test_every_fresh_client_gets_its_response covers fresh clients)."""
    cli = clients.get(name) if clients is not None else None
    if cli is None:
        cli = node.create_client(srv_type, name)
        if clients is not None:
            clients[name] = cli
    assert cli.wait_for_service(timeout_sec=timeout), f"service {name} not available"
    fut = cli.call_async(request)
    end = time.monotonic() + timeout
    while not fut.done() and time.monotonic() < end:
        time.sleep(0.01)
    assert fut.done(), f"{name}: no response"
    return fut.result()


def stop(proc, timeout=15):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=timeout)
    except Exception:
        proc.kill()
        out, err = proc.communicate()
    assert "panicked" not in err, err
    return proc.returncode, err


def test_services_pause_resume_play_next_set_rate_seek(morphwing_bin, tmp_path, rclpy_node):
    from morphwing_msgs.srv import Seek, SetRate
    from std_srvs.srv import Trigger

    # 4000 messages, 10 ms apart: at rate 4 the bag still plays 10 s after the rate change,
    # so the calls after it find the player playing even when one waits for a DDS repair.
    rec = rate_bag(tmp_path / "b", 100, 40.0, topic="/c")
    node = rclpy_node("controls_test")
    col = Collector(node, "/c")
    proc = start_play(morphwing_bin, tmp_path / "b", "--start-paused", "--wait-for-subscribers", 1)
    clients = {}
    try:
        def trig(name):
            return call(node, Trigger, f"/morphwing_player/{name}", Trigger.Request(),
                        clients=clients)

        # The clients first, so that discovery has settled before their first calls.
        for name in ["play_next", "resume", "pause"]:
            clients[f"/morphwing_player/{name}"] = node.create_client(
                Trigger, f"/morphwing_player/{name}")
        clients["/morphwing_player/set_rate"] = node.create_client(
            SetRate, "/morphwing_player/set_rate")
        clients["/morphwing_player/seek"] = node.create_client(Seek, "/morphwing_player/seek")
        # Paused: nothing is published.
        time.sleep(1.0)
        assert len(col) == 0
        for _ in range(3):
            r = trig("play_next")
            assert r.success, r.message
        wait_until(lambda: len(col) >= 3, 5, "three stepped messages")
        time.sleep(0.3)
        assert col.data() == [delivered(d) for _, d in rec[:3]]
        # Resume: about 100 messages per second.
        assert trig("resume").success
        wait_until(lambda: len(col) >= 60, 5, "messages after resume")
        r = call(node, SetRate, "/morphwing_player/set_rate", SetRate.Request(rate=0.0),
                 clients=clients)
        assert not r.success and "rate" in r.message
        r = call(node, SetRate, "/morphwing_player/set_rate", SetRate.Request(rate=4.0),
                 clients=clients)
        assert r.success, r.message
        t_rate = time.time_ns()
        # The callbacks run in this process's executor, which may lag behind DDS reception:
        # wait until a message received after the window is in (they arrive in order).
        wait_until(lambda: col.reception_times()[-1] > t_rate + 8e8, 10,
                   "messages received 0.8 s after the rate change")
        # The playback rate is bag time over wall time, both of the messages (bag index and DDS
        # reception time, not this process's executor): the median slope between message i
        # and i + n/2 of those received 0.2 .. 0.8 s after the change.
        index = {delivered(d): i for i, (_, d) in enumerate(rec)}
        got = list(zip(col.reception_times(), col.data()))
        win = [(rx, rec[index[d]][0]) for rx, d in got if t_rate + 2e8 <= rx <= t_rate + 8e8]
        assert len(win) >= 120, f"{len(win)} messages in 0.6 s at rate 4 (want ~240)"
        rx, bag = (np.array(x, dtype=np.float64) for x in zip(*win))
        h = len(win) // 2
        rate = float(np.median((bag[h:] - bag[:len(win) - h]) / (rx[h:] - rx[:len(win) - h])))
        print(f"rate 4: {len(win)} messages in the window, playback rate {rate:.3f}")
        assert 3.4 < rate < 4.6, f"playback rate {rate:.3f} after set_rate 4"
        # play_next while playing is refused.
        assert not trig("play_next").success
        r = trig("pause")
        assert r.success, r.message
        t_pause = time.time_ns()
        time.sleep(0.7)  # paused: nothing may be received in this time
        # Seek outside the bag: refused; inside: the next message is the one at that time.
        from builtin_interfaces.msg import Time

        def at(ns):
            return Seek.Request(time=Time(sec=ns // 10**9, nanosec=ns % 10**9))

        r = call(node, Seek, "/morphwing_player/seek", at(rec[-1][0] + 10**9), clients=clients)
        assert not r.success and "outside" in r.message
        r = call(node, Seek, "/morphwing_player/seek", at(rec[900][0]), clients=clients)
        assert r.success, r.message
        t_resume = time.time_ns()
        assert trig("resume").success
        wait_until(lambda: sum(rx >= t_resume for rx in col.reception_times()) >= 100, 10,
                   "the rest after the seek")
        # Split by DDS reception time, not by what the executor had delivered when.
        got = list(zip(col.reception_times(), col.data()))
        before = [d for rx, d in got if rx <= t_pause + 1e8]
        paused = [rx for rx, _ in got if t_pause + 1e8 < rx < t_resume]
        after = [d for rx, d in got if rx >= t_resume]
        assert not paused, f"{len(paused)} messages received while paused"
        assert before == [delivered(d) for _, d in rec[:len(before)]]
        assert after[:100] == [delivered(d) for _, d in rec[900:1000]]
        code, err = stop(proc, timeout=20)
        assert code == 0, err[-3000:]
    finally:
        if proc.poll() is None:
            # Failed above: the player's log says what it saw.
            _, err = stop(proc)
            print(err[-6000:])


def test_loop_resends_latched_topics_at_every_pass(morphwing_bin, tmp_path, rclpy_node):
    msgs = [("/state", T0 + 100_000_000, string_cdr("state 0")),
            ("/state", T0 + 1_000_000_000, string_cdr("state 1"))]
    msgs += [("/tick", T0 + i * 100_000_000 + 1, string_cdr(f"tick {i}")) for i in range(15)]
    msgs.sort(key=lambda m: m[1])
    write_bag(tmp_path / "b", [
        {"name": "/state", "type": "std_msgs/msg/String",
         "qos": qos_yaml("reliable", "transient_local", 1)},
        {"name": "/tick", "type": "std_msgs/msg/String"},
    ], msgs)
    node = rclpy_node("loop_test")
    state = Collector(node, "/state", durability="transient_local")
    ticks = Collector(node, "/tick")
    # Play from 0.5 s: "state 0" (0.1 s) lies before the start point, "state 1" inside.
    proc = start_play(morphwing_bin, tmp_path / "b", "--loop", "--start-offset", 0.5,
                      "--wait-for-subscribers", 2)
    try:
        wait_until(lambda: ticks.data().count(delivered(string_cdr("tick 14"))) >= 3, 20, "three passes")
        # A subscriber joining now gets the latched state from the publisher's history.
        late = Collector(node, "/state", durability="transient_local")
        wait_until(lambda: len(late) >= 1, 5, "the latched state for a late subscriber")
        code, err = stop(proc)
        assert code == 0, err[-3000:]
    finally:
        if proc.poll() is None:
            proc.kill()
    s = [d[8:].rstrip(b"\0").decode(errors="replace") for d in state.data()]
    passes = ticks.data().count(delivered(string_cdr("tick 14")))
    # Every pass: the state before the start point first, then the one inside the pass.
    assert s[:2 * passes] == ["state 0", "state 1"] * passes, s
    assert late.data()[-1] in (delivered(string_cdr("state 0")), delivered(string_cdr("state 1")))
    # The ticks of each pass: 5 .. 14 (0.5 s .. 1.4 s).
    t = [d[8:].rstrip(b"\0").decode(errors="replace") for d in ticks.data()]
    assert t[:10] == [f"tick {i}" for i in range(5, 15)]


def test_clock_drives_a_use_sim_time_node(morphwing_bin, tmp_path, domain_id):
    require_env()
    rec = rate_bag(tmp_path / "b", 50, 3.0, topic="/c")
    sub = Subscriber(tmp_path, [{"name": "/c", "type": "std_msgs/msg/String"}], expect=len(rec),
                     timeout=30, env=dict(os.environ), use_sim_time=True, clock_samples=True)
    try:
        play(morphwing_bin, tmp_path / "b", "--rate", 2, "--wait-for-subscribers", 1,
             "--clock", "100")
        res = sub.result()
    finally:
        sub.kill()
    samples = np.array([s for s in res["clock"] if s[1] > 0], dtype=np.float64)
    assert len(samples) > 50, f"the node's clock never followed /clock ({len(res['clock'])} samples)"
    sim = samples[:, 1]
    start, end = rec[0][0], rec[-1][0]
    # The node's time is the bag's time ...
    assert sim.min() >= start - 1e6 and sim.max() <= end + 50e6, (sim.min() - start, sim.max() - end)
    # ... running at the playback rate (2) while playing.
    playing = (sim > start + 0.2e9) & (sim < end - 0.2e9)
    slope = np.polyfit(samples[playing, 0], sim[playing], 1)[0]
    assert abs(slope - 2.0) < 0.1, slope
    assert np.all(np.diff(sim) >= 0), "sim time went backwards"


def _select_run(morphwing_bin, tmp_path, rclpy_node, args, wait_subs, name):
    node = rclpy_node(f"select_{name}")
    cols = {t: Collector(node, t) for t in ["/a", "/b", "/uav/c", "/x"]}
    play(morphwing_bin, tmp_path / "b", "--wait-for-subscribers", wait_subs, *args)
    time.sleep(0.5)
    counts = {t: len(c) for t, c in cols.items()}
    # Gone before the next run, so that its --wait-for-subscribers counts only its own.
    for c in cols.values():
        node.destroy_subscription(c.sub)
    return counts, cols


def test_topic_selection_and_remap(morphwing_bin, tmp_path, rclpy_node):
    msgs = []
    for i in range(20):
        for k, t in enumerate(["/a", "/b", "/uav/c"]):
            msgs.append((t, T0 + i * 20_000_000 + k, string_cdr(f"{t} {i}")))
    write_bag(tmp_path / "b", [{"name": t, "type": "std_msgs/msg/String"}
                               for t in ["/a", "/b", "/uav/c"]], msgs)
    n, _ = _select_run(morphwing_bin, tmp_path, rclpy_node, ["--topics", "/a"], 1, "topics")
    assert n == {"/a": 20, "/b": 0, "/uav/c": 0, "/x": 0}
    n, _ = _select_run(morphwing_bin, tmp_path, rclpy_node, ["--regex", "/uav/.*"], 1, "regex")
    assert n == {"/a": 0, "/b": 0, "/uav/c": 20, "/x": 0}
    n, _ = _select_run(morphwing_bin, tmp_path, rclpy_node, ["--exclude", "/b"], 2, "exclude")
    assert n == {"/a": 20, "/b": 0, "/uav/c": 20, "/x": 0}
    n, cols = _select_run(morphwing_bin, tmp_path, rclpy_node,
                          ["--topics", "/a", "/b", "--remap", "/a:=/x"], 2, "remap")
    assert n == {"/a": 0, "/b": 20, "/uav/c": 0, "/x": 20}
    assert cols["/x"].data() == [delivered(string_cdr(f"/a {i}")) for i in range(20)]
    r = play(morphwing_bin, tmp_path / "b", "--regex", "(", check=False)
    assert r.returncode != 0 and "--regex" in r.stderr
    r = play(morphwing_bin, tmp_path / "b", "--topics", "/nothing", check=False)
    assert r.returncode != 0 and "no topic" in r.stderr


def test_start_offset_playback_duration_delay(morphwing_bin, tmp_path, rclpy_node):
    rec = rate_bag(tmp_path / "b", 100, 2.0, topic="/c")
    node = rclpy_node("offset_test")
    col = Collector(node, "/c")
    t0 = time.time_ns()
    play(morphwing_bin, tmp_path / "b", "--start-offset", 0.5, "--playback-duration", 0.5,
         "--delay", 1.0, "--wait-for-subscribers", 1)
    # The player ends once the reader acknowledged; the executor may still be delivering.
    want = [delivered(d) for _, d in rec[50:101]]
    wait_until(lambda: len(col) >= len(want), 10, f"{len(want)} messages")
    time.sleep(0.2)  # anything beyond them (which would fail below) has time to show up
    # 0.5 s .. 1.0 s inclusive: messages 50 .. 100.
    assert col.data() == want
    # Timing at DDS reception (system clock, ns), not in this process's Python executor.
    rx = col.reception_times()
    assert (rx[0] - t0) / 1e9 >= 1.0, "played before --delay had passed"
    span = (rx[-1] - rx[0]) / 1e9
    # 0.5 s of bag at rate 1 (a stall of the machine may shift one end by tens of ms).
    assert 0.4 < span < 0.7, span


def test_every_fresh_client_gets_its_response(morphwing_bin, tmp_path, rclpy_node):
    """A client created just before its call (as `ros2 service call` does, and `call` above)
    sends its request as soon as it sees the service; the player may not have discovered the
    client's response reader yet, and a response written then reaches only the node's older
    clients of the same service, which drop it. Every such call must still get its response
    (rmw_fastrtps's own servers wait for that reader too). The earlier clients stay alive, as in
    the test above, where one response was lost this way."""
    from std_srvs.srv import Trigger

    rate_bag(tmp_path / "b", 100, 10.0, topic="/c")
    node = rclpy_node("fresh_clients")
    proc = start_play(morphwing_bin, tmp_path / "b", "--start-paused")
    try:
        lost, took = [], []
        for i in range(20):
            cli = node.create_client(Trigger, "/morphwing_player/pause")
            assert cli.wait_for_service(timeout_sec=10), "service not available"
            t = time.monotonic()
            fut = cli.call_async(Trigger.Request())
            # Fast DDS repairs a request that reached the player before the player had
            # discovered the client's writer at its next periodic heartbeat, 3 s later.
            while not fut.done() and time.monotonic() - t < 8.0:
                time.sleep(0.005)
            if not fut.done():
                lost.append(i)
                continue
            took.append(time.monotonic() - t)
            assert fut.result().success, fut.result().message
        print(f"20 fresh clients: {len(lost)} responses lost; response times [ms]: "
              f"{[round(x * 1e3) for x in took]}")
        assert not lost, f"no response to calls {lost}"
    finally:
        rc, err = stop(proc)
    assert rc == 0, err[-3000:]

"""Real launches of small configurations with simple child processes (`sh -c` scripts): prefixed
whole-line output, start order with ready_when, respawn with its count, on_exit: shutdown,
reverse-order stop on SIGINT and SIGTERM with the grace periods honoured and escalated, and the
exit code."""

from __future__ import annotations

import json
import re
import signal
import time

from launch_helpers import launch, run, write_config  # noqa: F401  (launch is a fixture)

# A node that prints NAME up, then waits; on SIGINT it prints NAME got INT, takes a second to
# "finish its work", prints NAME done and exits 0 (the shape of a recorder closing its bag).
TRAP = (
    "trap 'echo {n} got INT; sleep 1; echo {n} done; exit 0' INT; "
    "trap 'echo {n} got TERM; exit 143' TERM; "
    "echo {n} up; while true; do sleep 0.05; done"
)


def trap_node(name: str, extra: str = "") -> str:
    return f"  - name: {name}\n    command: [sh, -c, \"{TRAP.format(n=name)}\"]\n{extra}"


def test_prefixed_output_and_exit_code_zero(launch, tmp_path):
    cfg = write_config(
        tmp_path,
        "nodes:\n"
        "  - name: alpha\n    command: [sh, -c, 'echo one; echo two >&2; printf \"no newline at the end\"']\n"
        "  - name: beta_2\n    command: [sh, -c, 'echo three']\n",
    )
    l = launch(cfg)
    assert l.wait(30) == 0, l.text()
    out = l.out()
    assert "[alpha] one" in out and "[alpha] two" in out and "[beta_2] three" in out, l.text()
    assert "[alpha] no newline at the end" in out, "a last line without newline was lost"
    for line in out:
        assert re.match(r"^\[(alpha|beta_2|launch)\] ", line), f"line without a prefix: {line!r}"
        assert "\x1b[" not in line, f"colour in a pipe: {line!r}"
    assert l.find(r"^\[launch\] summary:"), l.text()
    assert l.find(r"^\[launch\]   alpha\s+ok: exited 0"), l.text()
    assert l.find(r"^\[launch\] every node ended well"), l.text()


def test_lines_never_interleave(launch, tmp_path):
    """Two nodes write 3000 long lines each as fast as they can: every line arrives whole,
    with its own prefix."""
    script = "i=0; while [ $i -lt 3000 ]; do printf '%s-%05d-%s\\n' {n} $i {pad}; i=$((i+1)); done"
    pad = "x" * 3000
    cfg = write_config(
        tmp_path,
        "nodes:\n"
        f"  - name: a\n    command: [sh, -c, \"{script.format(n='a', pad=pad)}\"]\n"
        f"  - name: b\n    command: [sh, -c, \"{script.format(n='b', pad=pad)}\"]\n",
    )
    l = launch(cfg)
    assert l.wait(120) == 0, l.text()[-3000:]
    rx = re.compile(r"^\[(a|b)\] (a|b)-(\d{5})-" + pad + "$")
    seen = {"a": [], "b": []}
    for line in l.out():
        if line.startswith("[launch] "):
            continue
        m = rx.match(line)
        assert m and m.group(1) == m.group(2), f"a broken line: {line[:120]!r}...{line[-40:]!r}"
        seen[m.group(1)].append(int(m.group(3)))
    assert seen["a"] == list(range(3000)) and seen["b"] == list(range(3000))


def test_start_order_waits_for_ready_when(launch, tmp_path):
    cfg = write_config(
        tmp_path,
        "nodes:\n"
        "  - name: late\n"
        "    command: [sh, -c, 'echo late starting; sleep 1.5; echo late READY now; sleep 30']\n"
        "    ready_when: {log: 'READY now$'}\n"
        "  - name: after_log\n"
        "    command: [sh, -c, 'echo after_log running']\n"
        "    depends_on: [late]\n"
        "  - name: after_delay\n"
        "    command: [sh, -c, 'echo after_delay running']\n"
        "    depends_on: [{node: after_log, ready_when: {delay: 1.0}}]\n"
        "  - name: watcher\n"
        "    command: [sh, -c, 'echo watcher running']\n"
        "    depends_on: [{node: after_log, ready_when: exited}]\n",
    )
    l = launch(cfg)
    l.wait_for(r"^\[after_delay\] after_delay running", 60)
    l.wait_for(r"^\[watcher\] watcher running", 60)
    l.signal(signal.SIGINT)
    assert l.wait(30) == 0, l.text()
    i_ready, t_ready, _ = l.first(r"^\[late\] late READY now")
    i_start, t_start, _ = l.first(r"^\[launch\] after_log: started")
    assert i_start > i_ready, "after_log started before late printed its ready line:\n" + l.text()
    assert t_start - l.first(r"^\[launch\] late: started")[1] >= 1.4, l.text()
    _, t_al, _ = l.first(r"^\[launch\] after_log: started")
    _, t_ad, _ = l.first(r"^\[launch\] after_delay: started")
    assert t_ad - t_al >= 0.95, f"the 1 s delay was not waited: {t_ad - t_al:.3f} s"
    assert l.first(r"^\[launch\] watcher: started")[0] > l.first(r"^\[launch\] after_log: exited 0")[0]


def test_ready_timeout_fails_the_launch(launch, tmp_path):
    cfg = write_config(
        tmp_path,
        "nodes:\n"
        + trap_node("slow", "    ready_when: {log: never printed, timeout_s: 1.0}\n")
        + "  - name: blocked\n    command: [sh, -c, 'echo should not run']\n    depends_on: [slow]\n",
    )
    l = launch(cfg)
    rc = l.wait(30)
    assert rc == 1, l.text()
    assert l.find(r"^\[launch\] slow: not ready 1(\.0)? s after its start"), l.text()
    assert not l.find(r"should not run"), l.text()
    assert l.find(r"^\[launch\]   blocked\s+not started"), l.text()
    assert l.find(r"^\[launch\]   slow\s+FAILED: not ready"), l.text()


def test_respawn_on_failure_counts_and_gives_up(launch, tmp_path):
    cfg = write_config(
        tmp_path,
        "nodes:\n"
        "  - name: crashy\n    command: [sh, -c, 'echo crashy run; exit 3']\n"
        "    respawn: {policy: on-failure, max_restarts: 2, delay_s: 0.3}\n"
        + trap_node("steady"),
    )
    l = launch(cfg)
    rc = l.wait(60)
    assert rc == 1, l.text()
    assert len(l.find(r"^\[crashy\] crashy run$")) == 3, "started once plus two restarts:\n" + l.text()
    assert l.find(r"crashy: exited 3 .*restarting in 0.3 s \(restart 1 of 2\)"), l.text()
    assert l.find(r"crashy: exited 3 .*restarting in 0.3 s \(restart 2 of 2\)"), l.text()
    assert l.find(r"crashy: exited 3, gave up after 2 restarts"), l.text()
    # Giving up stops the launch: steady is stopped cleanly and still ended well.
    assert l.find(r"^\[steady\] steady got INT"), l.text()
    assert l.find(r"^\[launch\]   steady\s+ok: stopped with SIGINT, exited 0"), l.text()
    assert l.find(r"^\[launch\]   crashy\s+FAILED"), l.text()
    starts = [t for _, t, _ in l.find(r"^\[launch\] crashy: started")]
    assert len(starts) == 3 and all(b - a >= 0.29 for a, b in zip(starts, starts[1:])), "respawn delay not honoured"


def test_respawn_recovers(launch, tmp_path):
    """Fails twice, then runs: the launch goes on and ends well."""
    counter = tmp_path / "count"
    cfg = write_config(
        tmp_path,
        "nodes:\n"
        f"  - name: flaky\n    command: [sh, -c, 'n=$(cat {counter} 2>/dev/null || echo 0); n=$((n+1)); echo $n > {counter}; "
        "echo flaky attempt $n; [ $n -ge 3 ] && exit 0; exit 1']\n"
        "    respawn: {policy: on-failure, max_restarts: 5, delay_s: 0.1}\n",
    )
    l = launch(cfg)
    assert l.wait(30) == 0, l.text()
    assert [line for _, _, line in l.find(r"^\[flaky\] ")] == [f"[flaky] flaky attempt {i}" for i in (1, 2, 3)]
    assert l.find(r"^\[launch\]   flaky\s+ok: exited 0 .*restarted 2 times"), l.text()


def test_on_exit_shutdown_stops_the_others_in_reverse_order(launch, tmp_path):
    cfg = write_config(
        tmp_path,
        "nodes:\n"
        + trap_node("first")
        + trap_node("second", "    depends_on: [first]\n    ready_when: {log: second up}\n")
        + "  - name: vehicle\n    command: [sh, -c, 'echo flying; sleep 1; echo landed']\n"
        "    depends_on: [second]\n    on_exit: shutdown\n",
    )
    l = launch(cfg)
    assert l.wait(60) == 0, l.text()
    assert l.find(r"^\[launch\] stopping: vehicle ended \(on_exit: shutdown\)"), l.text()
    i2, _, _ = l.first(r"^\[second\] second got INT")
    i2d, _, _ = l.first(r"^\[second\] second done")
    i1, _, _ = l.first(r"^\[first\] first got INT")
    assert i2 < i2d < i1, "second must be stopped (and done) before first is signalled:\n" + l.text()


def _stop_in_reverse_order(launch, tmp_path, sig):
    cfg = write_config(
        tmp_path,
        "nodes:\n"
        + trap_node("a", "    ready_when: {log: a up}\n")
        + trap_node("b", "    depends_on: [a]\n    ready_when: {log: b up}\n")
        + trap_node("c", "    depends_on: [b]\n    stop: {grace_s: 5}\n"),
    )
    l = launch(cfg)
    l.wait_for(r"^\[c\] c up", 60)
    t0 = time.monotonic()
    l.signal(sig)
    assert l.wait(60) == 0, l.text()
    elapsed = time.monotonic() - t0
    order = [line.split("] ", 1)[1] for _, _, line in l.find(r"^\[(a|b|c)\] . (got INT|done)$")]
    assert order == ["c got INT", "c done", "b got INT", "b done", "a got INT", "a done"], l.text()
    # Each took its second and was waited for, one after the other: no escalation.
    assert elapsed >= 2.9, f"stopped in {elapsed:.2f} s: the 1 s shutdowns were not waited for"
    assert not l.find(r"still running|SIGKILL|got TERM"), l.text()
    for n in "abc":
        assert l.find(rf"^\[launch\]   {n}\s+ok: stopped with SIGINT, exited 0"), l.text()
    name = "SIGINT" if sig == signal.SIGINT else "SIGTERM"
    assert l.find(rf"^\[launch\] stopping: {name} received"), l.text()


def test_sigint_stops_in_reverse_order_with_grace(launch, tmp_path):
    _stop_in_reverse_order(launch, tmp_path, signal.SIGINT)


def test_sigterm_stops_in_reverse_order_with_grace(launch, tmp_path):
    _stop_in_reverse_order(launch, tmp_path, signal.SIGTERM)


def test_grace_exceeded_escalates_and_fails(launch, tmp_path):
    stubborn = "trap 'echo stubborn ignores INT' INT; trap 'echo stubborn ignores TERM' TERM; echo stubborn up; while true; do sleep 0.05; done"
    cfg = write_config(
        tmp_path,
        "nodes:\n"
        f"  - name: stubborn\n    command: [sh, -c, \"{stubborn}\"]\n    stop: {{grace_s: 0.5, term_grace_s: 0.5}}\n",
    )
    l = launch(cfg)
    l.wait_for(r"^\[stubborn\] stubborn up", 60)
    l.signal(signal.SIGINT)
    assert l.wait(30) == 1, l.text()
    assert l.find(r"^\[stubborn\] stubborn ignores INT"), l.text()
    assert l.find(r"stubborn: still running 0.5 s after SIGINT: SIGTERM"), l.text()
    assert l.find(r"^\[stubborn\] stubborn ignores TERM"), l.text()
    assert l.find(r"stubborn: still running after SIGTERM: SIGKILL"), l.text()
    assert l.find(r"^\[launch\]   stubborn\s+FAILED: stopped with SIGINT, killed by SIGKILL"), l.text()


def test_second_interrupt_escalates(launch, tmp_path):
    slow = "trap 'echo slow got INT; sleep 20; exit 0' INT; echo slow up; while true; do sleep 0.05; done"
    cfg = write_config(tmp_path, f"nodes:\n  - name: slow\n    command: [sh, -c, \"{slow}\"]\n    stop: {{grace_s: 30}}\n")
    l = launch(cfg)
    l.wait_for(r"^\[slow\] slow up", 60)
    t0 = time.monotonic()
    l.signal(signal.SIGINT)
    l.wait_for(r"^\[slow\] slow got INT", 30)
    l.signal(signal.SIGINT)
    rc = l.wait(30)
    assert time.monotonic() - t0 < 15, "the second Ctrl-C did not escalate"
    assert l.find(r"SIGINT again: SIGTERM to every node still running"), l.text()
    # Killed by the launcher's own SIGTERM: stopped as asked, not a failure.
    assert rc == 0, l.text()
    assert l.find(r"^\[launch\]   slow\s+ok: stopped with SIGINT, killed by SIGTERM"), l.text()


def test_failed_node_gives_exit_code_one(launch, tmp_path):
    cfg = write_config(
        tmp_path,
        "nodes:\n  - name: good\n    command: [sh, -c, 'echo fine']\n  - name: bad\n    command: [sh, -c, 'echo oops; exit 7']\n",
    )
    l = launch(cfg)
    assert l.wait(30) == 1, l.text()
    assert l.find(r"^\[launch\]   bad\s+FAILED: exited 7"), l.text()
    assert l.find(r"^\[launch\]   good\s+ok: exited 0"), l.text()
    assert l.find(r"^\[launch\] the launch failed: bad did not end well"), l.text()


def test_missing_program_fails_cleanly(launch, tmp_path):
    cfg = write_config(tmp_path, "nodes:\n  - name: ghost\n    command: [/nonexistent/program]\n" + trap_node("other", "    depends_on: [ghost]\n"))
    l = launch(cfg)
    assert l.wait(30) == 1, l.text()
    assert l.find(r"ghost: cannot start `/nonexistent/program`"), l.text()
    assert l.find(r"^\[launch\]   other\s+FAILED: cannot start: ghost ended before it was ready"), l.text()


def test_environment_domain_and_colour(launch, tmp_path):
    cfg = write_config(
        tmp_path,
        "ros_domain: 77\nenvironment: {MW_A: top, MW_B: top}\nnodes:\n"
        "  - name: env\n    command: [sh, -c, 'echo A=$MW_A B=$MW_B D=$ROS_DOMAIN_ID NC=$NO_COLOR PY=$PYTHONUNBUFFERED']\n"
        "    environment: {MW_B: node}\n"
        "  - name: other\n    command: [sh, -c, 'echo D=$ROS_DOMAIN_ID']\n    ros_domain: 78\n",
    )
    l = launch(cfg)
    assert l.wait(30) == 0, l.text()
    assert "[env] A=top B=node D=77 NC=1 PY=1" in l.out(), l.text()
    assert "[other] D=78" in l.out(), l.text()
    l2 = launch(cfg, "--color", "always")
    assert l2.wait(30) == 0
    colored = [x for x in l2.out() if x.startswith("\x1b[")]
    assert any("[env]" in x for x in colored), l2.text()
    assert any(x.startswith("\x1b[1m[launch]") for x in colored), l2.text()


def test_morphwing_executable_is_overridable(launch, tmp_path, morphwing_bin):
    """`node:` and morphwing `command:` run $MORPHWING_EXE (else the running executable)."""
    fake = tmp_path / "fake-morphwing"
    fake.write_text("#!/bin/sh\necho fake morphwing: \"$@\"\n")
    fake.chmod(0o755)
    cfg = write_config(
        tmp_path,
        "nodes:\n  - name: uav_sim\n    node: uav-sim\n    args: [--url, 'udpin:127.0.0.1:1']\n"
        "  - name: rep\n    command: [report, some.mcap]\n",
    )
    l = launch(cfg, env={"MORPHWING_EXE": str(fake)})
    assert l.wait(30) == 0, l.text()
    assert "[uav_sim] fake morphwing: node uav-sim --url udpin:127.0.0.1:1" in l.out(), l.text()
    assert "[rep] fake morphwing: report some.mcap" in l.out(), l.text()
    r = run(morphwing_bin, "launch", str(cfg), "--dry-run", "--json")
    plan = json.loads(r.stdout)
    assert plan["processes"][0]["argv"][0] == str(morphwing_bin.resolve()) or plan["processes"][0]["argv"][0] == str(morphwing_bin)


def test_dry_run_text(morphwing_bin, tmp_path):
    cfg = write_config(
        tmp_path,
        "variables: {msg: hi there}\nnodes:\n  - name: a\n    command: [sh, -c, 'echo ${msg}']\n    environment: {K: v}\n"
        "  - name: b\n    command: [sh]\n    depends_on: [{node: a, ready_when: {log: up}}]\n    enabled: false\n",
    )
    r = run(morphwing_bin, "launch", str(cfg), "--dry-run")
    assert r.returncode == 0, r.stderr
    assert "$ sh -c 'echo hi there'" in r.stdout, r.stdout
    assert "env: K=v" in r.stdout, r.stdout
    assert "disabled: b" in r.stdout, r.stdout
    assert "msg = 'hi there'" in r.stdout, r.stdout

"""`morphwing launch` refuses a bad configuration before starting anything, with an error that
names the file, the line and the key (or the `--set` argument), and exits non-zero."""

from __future__ import annotations

import re

import pytest

from launch_helpers import run, write_config

GOOD = """\
name: t
variables:
  greeting: hello
nodes:
  - name: first
    command: [sh, -c, "echo ${greeting}"]
  - name: second
    command: [sh, -c, "echo two"]
    depends_on: [first]
"""


def refused(binary, tmp_path, text, *args) -> str:
    cfg = write_config(tmp_path, text)
    r = run(binary, "launch", str(cfg), *args, "--dry-run")
    assert r.returncode != 0, f"accepted:\n{text}\n{r.stdout}"
    assert r.stdout == "", f"printed a plan for a bad configuration:\n{r.stdout}"
    err = r.stderr.strip()
    assert str(cfg) in err, err
    return err


def at(err: str, line: int, key: str) -> None:
    assert re.search(rf":{line}:\d+: {re.escape(key)}: ", err), f"expected line {line} and key {key!r} in:\n{err}"


def test_good_config_is_accepted(morphwing_bin, tmp_path):
    cfg = write_config(tmp_path, GOOD)
    r = run(morphwing_bin, "launch", str(cfg), "--dry-run")
    assert r.returncode == 0, r.stderr
    assert "sh -c 'echo hello'" in r.stdout, r.stdout


def test_unknown_key(morphwing_bin, tmp_path):
    err = refused(morphwing_bin, tmp_path, GOOD.replace("    depends_on: [first]\n", "    depends_on: [first]\n    restart: always\n"))
    at(err, 10, "nodes[1] (second).restart")
    assert "unknown key `restart`" in err and "respawn" in err, err


def test_wrong_type(morphwing_bin, tmp_path):
    err = refused(morphwing_bin, tmp_path, GOOD + "    stop: {grace_s: forever}\n")
    at(err, 10, "nodes[1] (second).stop.grace_s")
    assert "expected a number, got `forever`" in err, err
    err = refused(morphwing_bin, tmp_path, GOOD.replace('command: [sh, -c, "echo two"]', "command: sh -c 'echo two'"))
    at(err, 8, "nodes[1] (second).command")
    assert "expected a list" in err, err


def test_missing_node(morphwing_bin, tmp_path):
    err = refused(morphwing_bin, tmp_path, GOOD + "  - name: third\n    args: [x]\n")
    at(err, 10, "nodes[2] (third).name")
    assert "neither `node`" in err, err
    err = refused(morphwing_bin, tmp_path, GOOD + "  - name: third\n    node: wing-sim\n")
    at(err, 11, "nodes[2] (third).node")
    assert "unknown value `wing-sim`" in err and "wing-deploy-sim" in err, err


def test_dependency_cycle(morphwing_bin, tmp_path):
    text = GOOD.replace('    command: [sh, -c, "echo ${greeting}"]\n', '    command: [sh, -c, "echo ${greeting}"]\n    depends_on: [second]\n')
    err = refused(morphwing_bin, tmp_path, text)
    assert "dependency cycle: first -> second -> first" in err, err
    at(err, 10, "nodes[1] (second).depends_on[0]")


def test_unknown_dependency(morphwing_bin, tmp_path):
    err = refused(morphwing_bin, tmp_path, GOOD.replace("depends_on: [first]", "depends_on: [frist]"))
    at(err, 9, "nodes[1] (second).depends_on[0]")
    assert "unknown dependency `frist`" in err and "first" in err, err


def test_bad_set(morphwing_bin, tmp_path):
    err = refused(morphwing_bin, tmp_path, GOOD, "--set", "nosuch=1")
    assert "--set nosuch=1" in err and "neither a variable (greeting)" in err, err
    err = refused(morphwing_bin, tmp_path, GOOD, "--set", "second.stop.grace_s=soon")
    assert "--set second.stop.grace_s=soon: second.stop.grace_s" in err or "--set second.stop.grace_s=soon: nodes[1] (second).stop.grace_s" in err, err
    assert "expected a number, got `soon`" in err, err
    err = refused(morphwing_bin, tmp_path, GOOD, "--set", "second.respwan=always")
    assert "unknown key `respwan`" in err, err
    err = refused(morphwing_bin, tmp_path, GOOD, "--set", "greeting")
    assert "expected KEY=VALUE" in err, err
    err = refused(morphwing_bin, tmp_path, GOOD, "bad-launch-arg")
    assert "NAME:=VALUE" in err, err


def test_unknown_variable_and_required_variable(morphwing_bin, tmp_path):
    err = refused(morphwing_bin, tmp_path, GOOD.replace("${greeting}", "${greting}"))
    at(err, 6, "nodes[0] (first).command[2]")
    assert "unknown variable `greting`" in err, err
    err = refused(morphwing_bin, tmp_path, GOOD.replace("  greeting: hello\n", "  greeting: {description: what to say}\n"))
    assert "`greeting` has no default" in err and "--set greeting=VALUE" in err, err
    cfg = write_config(tmp_path, GOOD.replace("  greeting: hello\n", "  greeting: {description: what to say}\n"))
    r = run(morphwing_bin, "launch", str(cfg), "greeting:=hi", "--dry-run")
    assert r.returncode == 0 and "'echo hi'" in r.stdout, r.stderr + r.stdout


def test_yaml_syntax_error_and_missing_file(morphwing_bin, tmp_path):
    err = refused(morphwing_bin, tmp_path, GOOD.replace("[first]", "[first"))
    assert re.search(r"test\.yaml:\d+:\d+: ", err), err
    r = run(morphwing_bin, "launch", str(tmp_path / "nope.yaml"))
    assert r.returncode != 0 and "nope.yaml: cannot read the file" in r.stderr, r.stderr


@pytest.mark.parametrize(
    "snippet, key, words",
    [
        ("    namespace: ns\n", "nodes[1] (second).namespace", ["not a ROS node"]),
        ("    ready_when: {log: 'a('}\n", "nodes[1] (second).ready_when.log", ["not a valid regular expression"]),
        ("    ros_domain: 999\n", "nodes[1] (second).ros_domain", ["0..=232"]),
        ("    respawn: sometimes\n", "nodes[1] (second).respawn", ["unknown value `sometimes`", "on-failure"]),
    ],
)
def test_more_errors_name_line_and_key(morphwing_bin, tmp_path, snippet, key, words):
    err = refused(morphwing_bin, tmp_path, GOOD + snippet)
    at(err, 10, key)
    for w in words:
        assert w in err, err

"""Each shipped launch-configs/*.yaml and its ROS 2 twin *.launch.xml start the same processes
with the same command lines, environment, respawn, shutdown and stop settings.

There is no `ros2 launch` on PyPI (the launch packages come with a ROS 2 install), so this test
reads the XML itself, the way ROS 2 Jazzy's launch frontend does: `<arg>` (command-line value,
else default), `<let>`, `<set_env>`, `<executable cmd name cwd on_exit respawn respawn_delay
respawn_max_retries sigterm_timeout sigkill_timeout if unless>` with `<env>` children, and the
substitutions `$(var)`, `$(env)`, `$(dirname)`, `$(eval)`, with the command line split as
launch.actions.ExecuteProcess._parse_cmdline splits it (text split with shlex, substitution
results kept whole). The YAML side is `morphwing launch FILE --dry-run --json`.
"""

from __future__ import annotations

import importlib
import json
import os
import pathlib
import shlex
import xml.etree.ElementTree as ET

import pytest

from launch_helpers import CONFIGS, run

# Attributes Jazzy's parsers read (launch ExecuteProcess.parse + Action.parse), per element; any
# other makes `ros2 launch` fail with "unexpected attribute".
KNOWN_ATTRS = {
    "launch": {"version"},
    "arg": {"name", "default", "description"},
    "let": {"name", "value"},
    "set_env": {"name", "value", "if", "unless"},
    "env": {"name", "value"},
    "executable": {
        "cmd", "name", "cwd", "launch-prefix", "output", "on_exit", "respawn", "respawn_delay",
        "respawn_max_retries", "sigterm_timeout", "sigkill_timeout", "shell", "emulate_tty", "if",
        "unless",
    },
}


class Subst:
    def __init__(self, name, args):
        self.name = name
        self.args = args  # list of values; a value is a list of parts (str | Subst)


class SubstParser:
    """The grammar of launch/share/launch/frontend/grammar.lark (Jazzy)."""

    def __init__(self, text):
        self.t = text
        self.i = 0

    def template(self):
        parts, buf = [], ""
        while self.i < len(self.t):
            if self.t.startswith("$(", self.i):
                if buf:
                    parts.append(buf)
                    buf = ""
                parts.append(self.subst())
            else:
                buf += self.t[self.i]
                self.i += 1
        if buf:
            parts.append(buf)
        return parts

    def subst(self):
        assert self.t.startswith("$(", self.i)
        self.i += 2
        j = self.i
        while self.i < len(self.t) and (self.t[self.i].isalnum() or self.t[self.i] in "_-"):
            self.i += 1
        name = self.t[j:self.i]
        args = []
        while self.i < len(self.t) and self.t[self.i] == " ":
            self.i += 1
            args.append(self.value())
        assert self.i < len(self.t) and self.t[self.i] == ")", f"unterminated substitution in {self.t!r}"
        self.i += 1
        return Subst(name, args)

    def value(self):
        parts, buf = [], ""
        if self.t[self.i] in "'\"":
            q = self.t[self.i]
            self.i += 1
            while self.t[self.i] != q:
                if self.t.startswith("$(", self.i):
                    if buf:
                        parts.append(buf)
                        buf = ""
                    parts.append(self.subst())
                elif self.t[self.i] == "\\" and self.t[self.i + 1] == q:
                    buf += q
                    self.i += 2
                else:
                    buf += self.t[self.i]
                    self.i += 1
            self.i += 1
        else:
            while self.i < len(self.t) and self.t[self.i] not in " )":
                if self.t.startswith("$(", self.i):
                    if buf:
                        parts.append(buf)
                        buf = ""
                    parts.append(self.subst())
                elif self.t[self.i] == "\\" and self.i + 1 < len(self.t):
                    buf += self.t[self.i + 1]
                    self.i += 2
                else:
                    buf += self.t[self.i]
                    self.i += 1
        if buf:
            parts.append(buf)
        return parts


class Context:
    def __init__(self, file: pathlib.Path, given: dict):
        self.file = file
        self.given = dict(given)
        self.vars: dict[str, str] = {}

    def perform(self, parts) -> str:
        return "".join(p if isinstance(p, str) else self.subst(p) for p in parts)

    def subst(self, s: Subst) -> str:
        args = [self.perform(a) for a in s.args]
        if s.name == "var":
            assert args[0] in self.vars, f"$(var {args[0]}) before its <arg>/<let> in {self.file.name}"
            return self.vars[args[0]]
        if s.name == "env":
            return os.environ.get(args[0], args[1] if len(args) > 1 else "")
        if s.name == "dirname":
            return str(self.file.parent)
        if s.name == "eval":
            modules = [m.strip() for m in (args[1].split(",") if len(args) > 1 else ["math"])]
            loc = {m: importlib.import_module(m) for m in modules}
            return str(eval(args[0], {}, loc))  # noqa: S307 - the launch file's own expression
        raise AssertionError(f"substitution $({s.name}) is not handled by this test")

    def text(self, attr: str) -> str:
        return self.perform(SubstParser(attr).template())

    def cmdline(self, cmd: str) -> list[str]:
        """launch.actions.ExecuteProcess._parse_cmdline, then each argument performed."""
        result, arg = [], []

        def append_arg():
            nonlocal arg
            result.append(arg)
            arg = []

        for sub in SubstParser(cmd).template():
            if isinstance(sub, str):
                tokens = shlex.split(sub)
                if not tokens:
                    append_arg()
                    continue
                if sub[0].isspace() and len(arg) != 0:
                    append_arg()
                arg.append(tokens[0])
                if len(tokens) > 1:
                    append_arg()
                    arg.append(tokens[-1])
                if len(tokens) > 2:
                    result.extend([t] for t in tokens[1:-1])
                if sub[-1].isspace():
                    append_arg()
            else:
                arg.append(sub)
        if arg:
            result.append(arg)
        return [self.perform(a) for a in result]


def truthy(v: str) -> bool:
    v = v.strip().lower()
    assert v in ("true", "false", "1", "0"), f"not a boolean: {v!r}"
    return v in ("true", "1")


def read_xml(path: pathlib.Path, given: dict) -> dict:
    root = ET.parse(path).getroot()
    assert root.tag == "launch"
    ctx = Context(path, given)
    env: dict[str, str] = {}
    procs = []
    args = []
    for el in root:
        assert el.tag in KNOWN_ATTRS, f"{path.name}: element <{el.tag}> is not handled"
        unknown = set(el.attrib) - KNOWN_ATTRS[el.tag]
        assert not unknown, f"{path.name}: <{el.tag}> has attributes Jazzy does not read: {unknown}"
        if el.tag == "arg":
            name = el.attrib["name"]
            args.append(name)
            if name in ctx.given:
                ctx.vars[name] = ctx.given.pop(name)
            else:
                assert "default" in el.attrib, f"{path.name}: argument {name} is required and was not given"
                ctx.vars[name] = ctx.text(el.attrib["default"])
        elif el.tag == "let":
            ctx.vars[el.attrib["name"]] = ctx.text(el.attrib["value"])
        elif el.tag == "set_env":
            env[ctx.text(el.attrib["name"])] = ctx.text(el.attrib["value"])
        elif el.tag == "executable":
            if "if" in el.attrib and not truthy(ctx.text(el.attrib["if"])):
                continue
            if "unless" in el.attrib and truthy(ctx.text(el.attrib["unless"])):
                continue
            penv = dict(env)
            for e in el:
                assert e.tag == "env", f"{path.name}: <{e.tag}> inside <executable>"
                assert not set(e.attrib) - KNOWN_ATTRS["env"]
                penv[ctx.text(e.attrib["name"])] = ctx.text(e.attrib["value"])
            a = el.attrib
            procs.append(
                {
                    "name": ctx.text(a["name"]),
                    "argv": ctx.cmdline(a["cmd"]),
                    "environment": penv,
                    "cwd": ctx.text(a["cwd"]) if "cwd" in a else None,
                    "on_exit": ctx.text(a.get("on_exit", "ignore")),
                    "respawn": truthy(ctx.text(a.get("respawn", "false"))),
                    "respawn_delay": float(a.get("respawn_delay", "0")),
                    "respawn_max_retries": int(a.get("respawn_max_retries", "-1")),
                    "sigterm_timeout": float(a.get("sigterm_timeout", "5")),
                    "sigkill_timeout": float(a.get("sigkill_timeout", "5")),
                }
            )
    assert not ctx.given, f"{path.name}: arguments given but not declared: {sorted(ctx.given)}"
    return {"args": args, "processes": procs}


def yaml_plan(binary, path: pathlib.Path, given: dict) -> dict:
    sets = [f"{k}:={v}" for k, v in given.items()]
    r = run(binary, "launch", str(path), *sets, "--dry-run", "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def yaml_as_xml(plan: dict) -> list[dict]:
    out = []
    for p in plan["processes"]:
        argv = list(p["argv"])
        if p["morphwing"]:
            argv[0] = "morphwing"
        rs = p["respawn"]
        assert p["stop"]["signal"] == "SIGINT", f"{p['name']}: ros2 launch always sends SIGINT first"
        out.append(
            {
                "name": p["name"],
                "argv": argv,
                "environment": p["environment"],
                "cwd": p.get("cwd"),
                "on_exit": p["on_exit"],
                "respawn": rs["policy"] != "never",
                "respawn_delay": rs["delay_s"] if rs["policy"] != "never" else 0.0,
                "respawn_max_retries": rs["max_restarts"] if rs["policy"] != "never" else -1,
                "sigterm_timeout": p["stop"]["grace_s"],
                "sigkill_timeout": p["stop"]["term_grace_s"],
            }
        )
    return out


SHIPPED = sorted(CONFIGS.glob("*.yaml"))
STAMP = "2026_01_02-03_04_05"
# Variables without a default, per configuration (given on both sides).
REQUIRED = {"replay": {"bag": "bags/some_flight"}}


def test_every_shipped_yaml_has_a_twin_and_the_three_are_there():
    names = {p.name for p in CONFIGS.iterdir()}
    for y in SHIPPED:
        assert y.name.replace(".yaml", ".launch.xml") in names, f"{y.name} has no .launch.xml twin"
    for x in CONFIGS.glob("*.launch.xml"):
        assert x.name.replace(".launch.xml", ".yaml") in names, f"{x.name} has no .yaml twin"
    for need in ("flight_test_sim.yaml", "flight_test_live.yaml", "replay.yaml"):
        assert need in names, f"launch-configs/{need} is missing"


@pytest.mark.parametrize("yaml_path", SHIPPED, ids=lambda p: p.stem)
@pytest.mark.parametrize("overrides", ["defaults", "every-variable"])
def test_yaml_and_xml_start_the_same_processes(morphwing_bin, yaml_path, overrides):
    stem = yaml_path.stem
    xml_path = yaml_path.with_name(stem + ".launch.xml")
    given = {"stamp": STAMP, **REQUIRED.get(stem, {})}
    plan = yaml_plan(morphwing_bin, yaml_path, given)
    if overrides == "every-variable":
        # A distinct value for every variable: an argument wired to the wrong place shows.
        given = {name: f"v_{name}" for name in plan["variables"]}
        plan = yaml_plan(morphwing_bin, yaml_path, given)
    xml = read_xml(xml_path, given)
    assert sorted(xml["args"]) == sorted(plan["variables"]), "the YAML variables and the XML arguments differ"
    ours = yaml_as_xml(plan)
    assert [p["name"] for p in xml["processes"]] == [p["name"] for p in ours], "not the same processes in the same order"
    for a, b in zip(ours, xml["processes"]):
        assert a == b, f"{stem}: process {a['name']} differs:\nYAML {a}\nXML  {b}"


def test_xml_stamp_default_is_the_rosbag2_format(morphwing_bin):
    """The XML's $(eval ...) stamp and the YAML's ${launch_stamp} have the same shape."""
    import re

    xml = read_xml(CONFIGS / "flight_test_sim.launch.xml", {})
    plan = yaml_plan(morphwing_bin, CONFIGS / "flight_test_sim.yaml", {})
    rx = re.compile(r"flight_test_sim_\d{4}_\d\d_\d\d-\d\d_\d\d_\d\d$")
    rec_x = next(p for p in xml["processes"] if p["name"] == "recorder")["argv"]
    rec_y = next(p for p in plan["processes"] if p["name"] == "recorder")["argv"]
    assert rx.search(rec_x[rec_x.index("-o") + 1]), rec_x
    assert rx.search(rec_y[rec_y.index("-o") + 1]), rec_y

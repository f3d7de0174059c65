"""Non-trivial values of ROS 2 messages, built from rclpy's own type introspection, and the
helpers to move them between rclpy objects, plain Python (YAML for the Rust peer) and compare
them field for field (NaN equal to NaN, float32 compared after rounding to float32)."""

from __future__ import annotations

import array
import importlib
import math
import random
import struct

import numpy as np

INT_RANGES = {
    "int8": (-(2**7), 2**7 - 1),
    "uint8": (0, 2**8 - 1),
    "octet": (0, 2**8 - 1),
    "char": (0, 2**8 - 1),
    "byte": (0, 2**8 - 1),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
}
FLOATS = ("float", "double")

UNICODE = ["", "Flügel ✈ 机翼 🚀", "x" * 300, "line\nbreak\ttab \"quoted\" \\ back", "ascii"]


def msg_class(type_name: str):
    """The rclpy class of `pkg/msg/Type` or `pkg/Type`."""
    parts = type_name.split("/")
    pkg, name = parts[0], parts[-1]
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def parse_type(t: str):
    """(base, kind, n) from an rclpy field type string: kind in single, fixed, seq, bounded."""
    if t.startswith("sequence<"):
        inner = t[len("sequence<") : -1]
        if "," in inner:
            base, n = inner.split(",")
            return base.strip(), "bounded", int(n)
        return inner, "seq", None
    if t.endswith("]"):
        base, n = t[:-1].split("[")
        return base, "fixed", int(n)
    return t, "single", None


def _scalar(base: str, variant: str, rng: random.Random, i: int):
    if base == "boolean":
        return bool((i + (variant == "edge")) % 2)
    if base in INT_RANGES:
        lo, hi = INT_RANGES[base]
        if variant == "edge":
            v = [lo, hi, 0, lo + 1, hi - 1][i % 5]
        else:
            v = rng.randint(lo, hi)
        # rclpy represents `byte` (octet) as a 1-byte bytes object.
        return bytes([v]) if base in ("octet", "byte") else v
    if base in FLOATS:
        if variant == "edge":
            vals = [math.nan, -1.5e300 if base == "double" else -3.0e38, math.inf, -math.inf, -0.0,
                    5e-324 if base == "double" else 1.4e-45, -123.456]
            return vals[i % len(vals)]
        v = rng.uniform(-1e6, 1e6)
        return struct.unpack("f", struct.pack("f", v))[0] if base == "float" else v
    if base.startswith("string") or base.startswith("wstring"):
        if variant == "edge":
            return UNICODE[1 + i % (len(UNICODE) - 1)]
        if variant == "empty":
            return ""
        return "".join(rng.choice("abcxyzÄÖü✈ ") for _ in range(rng.randint(1, 40)))
    raise ValueError(base)


def make_value(type_name: str, variant: str, rng: random.Random, depth: int = 0):
    """A message instance with every field set: variant 'edge' (NaN, infinities, extreme
    integers, unicode and long arrays), 'empty' (empty sequences and strings) or 'random'."""
    cls = msg_class(type_name)
    m = cls()
    for i, (name, t) in enumerate(cls.get_fields_and_field_types().items()):
        base, kind, n = parse_type(t)
        nested = "/" in base
        def one(j):
            if nested:
                return make_value(base, variant, rng, depth + 1)
            return _scalar(base, variant, rng, i + j)
        if kind == "single":
            v = one(0)
        elif kind == "fixed":
            v = [one(j) for j in range(n)]
        else:
            if variant == "empty":
                count = 0
            elif variant == "edge":
                count = (3 if depth else 7) if nested else (1000 if base != "string" else 5)
            else:
                count = rng.randint(1, 4 if nested else 20)
            if kind == "bounded":
                count = min(count, n)
            v = [one(j) for j in range(count)]
        if name == "stamp" or (nested and base == "builtin_interfaces/Time" and kind == "single"):
            v = msg_class("builtin_interfaces/Time")(sec=rng.randint(-(2**31), 2**31 - 1),
                                                     nanosec=rng.randint(0, 999_999_999))
        setattr(m, name, v)
    return m


def to_plain(m):
    """rclpy message -> plain Python (dicts, lists, numbers, strings), as YAML for serde."""
    if hasattr(m, "get_fields_and_field_types"):
        return {k: to_plain(getattr(m, k)) for k in m.get_fields_and_field_types()}
    if isinstance(m, (list, tuple, array.array, np.ndarray)):
        return [to_plain(x) for x in m]
    if isinstance(m, (bytes, bytearray)):
        return m[0] if len(m) == 1 else list(m)
    if isinstance(m, np.generic):
        return m.item()
    return m


def from_plain(type_name: str, d):
    """Plain Python (as parsed from the Rust peer's YAML) -> rclpy message."""
    cls = msg_class(type_name)
    m = cls()
    for name, t in cls.get_fields_and_field_types().items():
        base, kind, _ = parse_type(t)
        v = d[name]
        if "/" in base:
            v = from_plain(base, v) if kind == "single" else [from_plain(base, x) for x in v]
        elif base in ("octet", "byte"):
            v = bytes([v]) if kind == "single" else [bytes([x]) for x in v]
        setattr(m, name, v)
    return m


def _feq(a, b, f32: bool) -> bool:
    a, b = float(a), float(b)
    if f32:
        a = struct.unpack("f", struct.pack("f", a))[0]
        b = struct.unpack("f", struct.pack("f", b))[0]
    if math.isnan(a) and math.isnan(b):
        return True
    return a == b and math.copysign(1, a) == math.copysign(1, b)


def diff(type_name: str, a, b, path: str = "") -> list[str]:
    """Field-for-field differences between two messages of `type_name` (empty when equal)."""
    cls = msg_class(type_name)
    out = []
    for name, t in cls.get_fields_and_field_types().items():
        base, kind, _ = parse_type(t)
        va, vb = getattr(a, name), getattr(b, name)
        p = f"{path}.{name}" if path else name
        items_a = [va] if kind == "single" else list(va)
        items_b = [vb] if kind == "single" else list(vb)
        if len(items_a) != len(items_b):
            out.append(f"{p}: length {len(items_a)} != {len(items_b)}")
            continue
        for j, (x, y) in enumerate(zip(items_a, items_b)):
            q = p if kind == "single" else f"{p}[{j}]"
            if "/" in base:
                out += diff(base, x, y, q)
            elif base in FLOATS:
                if not _feq(x, y, base == "float"):
                    out.append(f"{q}: {x!r} != {y!r}")
            elif base == "boolean":
                if bool(x) != bool(y):
                    out.append(f"{q}: {x!r} != {y!r}")
            elif base in INT_RANGES:
                xi = x[0] if isinstance(x, (bytes, bytearray)) else int(x)
                yi = y[0] if isinstance(y, (bytes, bytearray)) else int(y)
                if xi != yi:
                    out.append(f"{q}: {x!r} != {y!r}")
            elif x != y:
                out.append(f"{q}: {x!r} != {y!r}")
    return out


# The types the interop tests exchange: all of morphwing_msgs, and the standard types the stack
# publishes.
MORPHWING_TYPES = [
    "morphwing_msgs/msg/UnitState",
    "morphwing_msgs/msg/WingDeploymentState",
    "morphwing_msgs/msg/WingSpan",
    "morphwing_msgs/msg/LockStatus",
    "morphwing_msgs/msg/VehicleState",
    "morphwing_msgs/msg/Airdata",
    "morphwing_msgs/msg/LinkPeer",
    "morphwing_msgs/msg/LinkStatus",
    "morphwing_msgs/msg/MavlinkFrame",
    "morphwing_msgs/msg/StatusText",
    "morphwing_msgs/msg/LoadFactor",
    "morphwing_msgs/msg/OverloadEvent",
]
STANDARD_TYPES = [
    "std_msgs/msg/String",
    "std_msgs/msg/Empty",
    "sensor_msgs/msg/Imu",
    "sensor_msgs/msg/NavSatFix",
    "sensor_msgs/msg/BatteryState",
    "diagnostic_msgs/msg/DiagnosticArray",
    "rosgraph_msgs/msg/Clock",
]
VARIANTS = ["edge", "empty", "random"]


def _yaml_loader():
    """A YAML loader that reads the floats serde_yaml writes (`1e300`, `5e-324`, `.nan`), which
    PyYAML's YAML 1.1 resolver would otherwise take for strings."""
    import re

    import yaml

    class Loader(yaml.SafeLoader):
        pass

    Loader.yaml_implicit_resolvers = {
        k: [r for r in v if r[0] != "tag:yaml.org,2002:float"]
        for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    Loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(
            r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
            |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
            |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
            |[-+]?\.(?:inf|Inf|INF)
            |\.(?:nan|NaN|NAN))$""",
            re.X,
        ),
        list("-+0123456789."),
    )
    return Loader


_LOADER = None


def load_yaml(text: str):
    """Parses YAML written by the Rust peer (serde_yaml)."""
    global _LOADER
    import yaml

    if _LOADER is None:
        _LOADER = _yaml_loader()
    return yaml.load(text, Loader=_LOADER)

"""Shared helpers of the Python side of the sprl graph, on the PyPI `cyclonedds` package (the DDS
that ROS 2's rmw_cyclonedds_cpp uses), without any ROS 2 Python package.

The message types are built from the interface package's own .msg files (msgs/msg/*.msg), so
they cannot drift from the Rust types: DDS type `sprl_msgs::msg::dds_::X_`, fields in file
order, CDR as ROS 2 puts it on the wire. Topics follow ROS 2's mapping: `rt/<absolute name>`.
"""

from __future__ import annotations

import os
import pathlib
import re

from cyclonedds.idl import make_idl_struct
import cyclonedds.idl.types as t

MSG_DIR = pathlib.Path(__file__).resolve().parents[2] / "msgs" / "msg"

_PRIMITIVES = {
    "bool": bool,
    "byte": t.uint8,
    "char": t.uint8,
    "uint8": t.uint8,
    "int8": t.int8,
    "int16": t.int16,
    "uint16": t.uint16,
    "int32": t.int32,
    "uint32": t.uint32,
    "int64": t.int64,
    "uint64": t.uint64,
    "float32": t.float32,
    "float64": t.float64,
    "string": str,
}

_FIELD = re.compile(r"^([a-z0-9]+)(\[\])?\s+([a-z][a-z0-9_]*)$")


def parse_msg(text: str) -> list[tuple[str, str, bool]]:
    """(name, base type, is sequence) for every field of a .msg text, in order."""
    fields = []
    for number, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        m = _FIELD.match(line)
        if not m or m.group(1) not in _PRIMITIVES:
            raise ValueError(f"line {number}: unsupported declaration {line!r}")
        fields.append((m.group(3), m.group(1), m.group(2) is not None))
    return fields


def load_types(msg_dir: pathlib.Path = MSG_DIR) -> dict:
    """One cyclonedds IdlStruct class per .msg file, keyed by message name."""
    types = {}
    for path in sorted(msg_dir.glob("*.msg")):
        name = path.stem
        fields = {}
        for field, base, sequence in parse_msg(path.read_text()):
            ty = _PRIMITIVES[base]
            fields[field] = t.sequence[ty] if sequence else ty
        types[name] = make_idl_struct(name + "_", f"sprl_msgs::msg::dds_::{name}_", fields)
    return types


def configure_loopback() -> None:
    """Points Cyclone at loopback with unicast discovery to 127.0.0.1 (what RustDDS listens on
    without multicast), unless the caller configured it already."""
    if "CYCLONEDDS_URI" in os.environ:
        return
    os.environ["CYCLONEDDS_URI"] = (
        "<CycloneDDS><Domain id=\"any\"><General><Interfaces>"
        "<NetworkInterface name=\"lo\"/></Interfaces></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        "<MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>"
        "<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery>"
        "</Domain></CycloneDDS>"
    )


def domain_id() -> int:
    """ROS_DOMAIN_ID as ROS 2 reads it (unset or empty: 0)."""
    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    return int(text) if text else 0


def dds_topic(name: str, namespace: str = "/sprl") -> str:
    """The DDS topic of a ROS 2 topic name relative to `namespace`."""
    absolute = name if name.startswith("/") else f"{namespace.rstrip('/')}/{name}"
    return "rt" + absolute


def per_episode_qos():
    """Reliable, volatile, deep history: the Rust nodes' per-episode profile."""
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration

    return Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(4096),
    )


def latched_qos():
    """Reliable, transient-local, depth 1: the Rust nodes' latched profile."""
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration

    return Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(1),
    )


def take_valid(reader, n: int) -> list:
    """Takes up to `n` samples from `reader`, leaving out the invalid ones (instance-state
    changes with no data, e.g. the unregistration a writer sends when it is deleted)."""
    from cyclonedds.internal import InvalidSample

    return [s for s in reader.take(N=n) if not isinstance(s, InvalidSample)]

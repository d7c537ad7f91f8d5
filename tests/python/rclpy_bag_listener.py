"""Listens to replayed topics as a ROS 2 user's rclpy node (rmw_fastrtps_cpp) and reports what
arrived, byte for byte.

    python rclpy_bag_listener.py --report report.json --timeout 120 \
        TOPIC=TYPE=RELIABILITY=COUNT ...

TOPIC is a ROS topic name, TYPE `sprl_msgs/msg/X`, RELIABILITY `reliable` or `best_effort`
(the recorded publisher's), COUNT the number of messages expected. Each topic gets a volatile
subscription (it matches volatile and transient-local writers) with the given reliability and a
history deep enough to hold every expected message, taking serialized messages (`raw=True`), so
what is compared is the bytes on the wire. Prints `listener: ready` once every subscription
exists, and exits once every topic has its COUNT messages, or at --timeout, writing a report:
per topic the number received and every message's bytes (hex) in arrival order.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def message_class(type_name: str):
    package, kind, name = type_name.split("/")
    if kind != "msg":
        raise SystemExit(f"listener: {type_name!r} is not a message type")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--report", required=True)
    parser.add_argument("--timeout", type=float, default=120.0)
    parser.add_argument("topics", nargs="+", help="TOPIC=TYPE=RELIABILITY=COUNT")
    args = parser.parse_args()

    rclpy.init()
    node = rclpy.create_node("bag_listener", namespace="/listener")
    received: dict[str, list[str]] = {}
    expected: dict[str, int] = {}
    subscriptions = []
    for spec in args.topics:
        try:
            topic, type_name, reliability, count = spec.split("=")
            count = int(count)
        except ValueError:
            raise SystemExit(f"listener: bad topic spec {spec!r}, want TOPIC=TYPE=RELIABILITY=COUNT")
        if reliability not in ("reliable", "best_effort"):
            raise SystemExit(f"listener: {topic}: reliability {reliability!r}")
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=max(count, 1),
            reliability=ReliabilityPolicy.RELIABLE if reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.VOLATILE,
        )
        received[topic] = []
        expected[topic] = count

        def take(data: bytes, topic: str = topic) -> None:
            received[topic].append(bytes(data).hex())

        subscriptions.append(node.create_subscription(message_class(type_name), topic, take, qos, raw=True))
    print("listener: ready", flush=True)
    deadline = time.monotonic() + args.timeout
    done = False
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if all(len(received[t]) >= expected[t] for t in expected):
            done = True
            break
    report = {
        "complete": done,
        "topics": {t: {"received": len(h), "hex": h} for t, h in received.items()},
    }
    with open(args.report, "w") as f:
        json.dump(report, f)
    print("listener:", json.dumps({t: len(h) for t, h in received.items()}), "complete" if done else "INCOMPLETE", flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0 if done else 1


if __name__ == "__main__":
    sys.exit(main())

"""Open the bags written by `cargo run -p sprl-rosbag --example demo_bag -- <out>` with readers
nobody here wrote, and check counts, times and decoded field values against the values the
demo records (the formulas below mirror rosbag/tests/common/mod.rs).

- Python `mcap` + `mcap-ros2-support`: every MCAP file on its own (profile, schemas, channels,
  zstd chunks, the `rosbag2` metadata record), messages decoded from the schema text.
- `rosbags`: the bag directory through metadata.yaml, messages decoded with types parsed from
  the definitions stored in the bag.

Usage: python tests/python/bag_check.py <out>   (exit status 0 only if every check passes)
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

T0 = 1_700_000_000_000_000_000
EPISODE_TOPIC = "/sprl/episode_result"
ITERATION_TOPIC = "/sprl/iteration"


class Expected:
    def __init__(self, iterations: int, episodes: int) -> None:
        self.iterations = iterations
        self.episodes = episodes

    def episode_time(self, i: int, e: int) -> int:
        return T0 + (i * (self.episodes + 1) + e) * 1_000_000

    def messages(self) -> list[tuple[str, int, dict]]:
        out = []
        for i in range(self.iterations):
            for e in range(self.episodes):
                out.append(
                    (
                        EPISODE_TOPIC,
                        self.episode_time(i, e),
                        {
                            "iteration": i,
                            "episode": e,
                            "context": [i + e / 100.0, -0.5 * e],
                            "reward": (i * 1000 + e) * 0.25,
                            "success": e % 3 == 0,
                            "label": f"it{i}-ep{e}",
                        },
                    )
                )
            out.append(
                (
                    ITERATION_TOPIC,
                    self.episode_time(i, self.episodes),
                    {
                        "iteration": i,
                        "mean": [float(i), 2.0 * i],
                        "covariance": [1.0, 0.0, 0.0, 1.0 / (i + 1)],
                        "mean_reward": i * 0.5,
                    },
                )
            )
        return out


def fields(topic: str, msg) -> dict:
    """The checked fields of a decoded message (either library's objects)."""
    if topic == EPISODE_TOPIC:
        return {
            "iteration": int(msg.iteration),
            "episode": int(msg.episode),
            "context": [float(x) for x in msg.context],
            "reward": float(msg.reward),
            "success": bool(msg.success),
            "label": str(msg.label),
        }
    return {
        "iteration": int(msg.iteration),
        "mean": [float(x) for x in msg.context_distribution.mean],
        "covariance": [float(x) for x in msg.context_distribution.covariance],
        "mean_reward": float(msg.mean_reward),
    }


class Checker:
    def __init__(self) -> None:
        self.passed = 0
        self.failed = 0

    def check(self, ok: bool, what: str) -> None:
        if ok:
            self.passed += 1
        else:
            self.failed += 1
            print(f"FAIL: {what}")


def split_index(p: Path) -> int:
    m = re.search(r"_(\d+)\.mcap$", p.name)
    return int(m.group(1)) if m else -1


def check_with_mcap(c: Checker, bag: Path, want: list, files: int) -> None:
    paths = sorted(bag.glob("*.mcap"), key=split_index)
    c.check(len(paths) == files, f"{bag}: {len(paths)} mcap files, want {files}")
    got = []
    for path in paths:
        with path.open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            c.check(reader.get_header().profile == "ros2", f"{path}: profile")
            summary = reader.get_summary()
            c.check(summary is not None, f"{path}: summary")
            c.check(
                all(ci.compression == "zstd" for ci in summary.chunk_indexes),
                f"{path}: zstd chunks",
            )
            c.check(
                {s.encoding for s in summary.schemas.values()} == {"ros2msg"},
                f"{path}: schema encoding",
            )
            for ch in summary.channels.values():
                c.check(ch.message_encoding == "cdr", f"{path}: {ch.topic} encoding")
                c.check(
                    "history: keep_last" in ch.metadata.get("offered_qos_profiles", ""),
                    f"{path}: {ch.topic} offered_qos_profiles",
                )
            names = [m.name for m in reader.iter_metadata()]
            c.check(names == ["rosbag2"], f"{path}: metadata records {names}")
            for schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=False
            ):
                c.check(message.data[:4] == b"\x00\x01\x00\x00", f"{path}: CDR header")
                c.check(
                    message.publish_time == message.log_time - 1000, f"{path}: publish time"
                )
                got.append((channel.topic, message.log_time, fields(channel.topic, decoded)))
    compare(c, f"mcap {bag.name}", got, want)


def check_with_rosbags(c: Checker, bag: Path, want: list) -> None:
    typestore = get_typestore(Stores.EMPTY)
    with Reader(bag) as reader:
        c.check(reader.message_count == len(want), f"rosbags {bag.name}: message_count")
        c.check(
            reader.duration == want[-1][1] - want[0][1] + 1, f"rosbags {bag.name}: duration"
        )
        counts = {conn.topic: conn.msgcount for conn in reader.connections}
        want_counts = {
            t: sum(1 for w in want if w[0] == t) for t in (EPISODE_TOPIC, ITERATION_TOPIC)
        }
        c.check(counts == want_counts, f"rosbags {bag.name}: counts {counts}")
        types = {}
        for conn in reader.connections:
            types.update(get_types_from_msg(conn.msgdef.data, conn.msgtype))
            qos = conn.ext.offered_qos_profiles
            c.check(len(qos) == 1, f"rosbags {bag.name}: {conn.topic} QoS parsed")
        typestore.register(types)
        got = []
        for conn, timestamp, raw in reader.messages():
            msg = typestore.deserialize_cdr(raw, conn.msgtype)
            got.append((conn.topic, timestamp, fields(conn.topic, msg)))
    compare(c, f"rosbags {bag.name}", got, want)


def compare(c: Checker, label: str, got: list, want: list) -> None:
    c.check(len(got) == len(want), f"{label}: {len(got)} messages, want {len(want)}")
    bad = [i for i, (g, w) in enumerate(zip(got, want)) if g != w]
    c.check(not bad, f"{label}: {len(bad)} messages differ, first {got[bad[0]] if bad else ''}")


def main() -> int:
    out = Path(sys.argv[1])
    manifest = json.loads((out / "manifest.json").read_text())
    c = Checker()
    for name, m in manifest.items():
        want = Expected(m["iterations"], m["episodes"]).messages()
        check_with_mcap(c, out / name, want, m["files"])
        check_with_rosbags(c, out / name, want)
    print(f"{c.passed} passed, {c.failed} failed")
    return 0 if c.failed == 0 and c.passed > 0 else 1


if __name__ == "__main__":
    sys.exit(main())

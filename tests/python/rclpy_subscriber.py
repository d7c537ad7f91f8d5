"""An rclpy node beside a running sprl graph, as a ROS 2 user's tool would be (rclpy on
rmw_fastrtps_cpp, the generated sprl_msgs types): it subscribes to every topic of the graph with
the QoS the graph offers and keeps every sample's serialized bytes; it can also publish foreign
messages (another run id) into every topic of the graph.

    python rclpy_subscriber.py --out DIR [--namespace /sprl] [--node rclpy_subscriber]
        [--run-id RUN --iterations N] [--publish FOREIGN_RUN_ID] [--linger 2] [--timeout 600]

The QoS is nodes/src/transport/topics.rs's table: reliable everywhere; volatile for the episode
topics (episode_requests and episode_results, an EpisodeRequestBatch / EpisodeResultBatch sample
per batch, and episode_retries), transient-local for contexts (the writer keeps 64) and the
latched topics (policy, context_distribution, summary, weights, and
markers, a visualization_msgs/MarkerArray without a run id, which every sample is decoded as; the
writer keeps 1). Reliability and durability are what decide matching; the reader keeps the last
4096 (as the episode topics' writers do) so that it never replaces a sample it has not handed on.

Prints `rclpy_subscriber: ready` once every subscription (and publisher) exists. With --run-id
and --iterations it stops `--linger` seconds after the summary of the run's last iteration, else
on SIGINT/SIGTERM or after --timeout (the linger counts from the last sample received, so that
what is still queued is taken). Then it writes DIR/report.json:

    {"ok": bool, "topics": {"/sprl/policy": {"received": n, "publishers": p, "bytes": b}, ...},
     "published": {"/sprl/policy": {"sent": n, "subscriptions": s}, ...}, "failure": "..."}

(`received`, `bytes`: the samples of the run, `--run-id`, or all without it; `foreign`: samples
of other runs, its own foreign ones included; `publishers`: the largest number of matched publishers the subscription had;
`graph_publishers`: the largest number of publishers the ROS graph listed on the topic, matched
or not; `subscriptions`:
the largest number of matched subscriptions of its foreign publisher), and DIR/<name>.bin per
topic (`/sprl/episode_results` -> `episode_results.bin`): every received sample as a 4-byte
little-endian length and the serialized bytes (CDR header included), in arrival order.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import signal
import struct
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

import sprl_msgs.msg as m
from visualization_msgs.msg import MarkerArray

# (relative name, type, transient-local, the writer's depth): nodes/src/transport/topics.rs's table.
TOPICS = [
    ("contexts", m.ContextBatch, True, 64),
    ("episode_requests", m.EpisodeRequestBatch, False, 4096),
    ("episode_results", m.EpisodeResultBatch, False, 4096),
    ("episode_retries", m.EpisodeRetry, False, 4096),
    ("context_distribution", m.ContextDistribution, True, 1),
    ("policy", m.Policy, True, 1),
    ("summary", m.IterationSummary, True, 1),
    ("weights", m.Weights, True, 1),
    ("markers", MarkerArray, True, 1),
]

# Types without a leading run id (the standard MarkerArray): kept whatever --run-id says,
# decoded with their generated type (ros-visualization-msgs) to check that they are well formed,
# and never published foreign.
NO_RUN_ID = (MarkerArray,)

# The reader's own history: at least the writer's, and deep enough that the callback's lag
# never replaces a sample.
READER_DEPTH = 100_000


def qos(transient: bool, depth: int | None) -> QoSProfile:
    """The graph's reliability and durability; KEEP_ALL (depth None) or KEEP_LAST depth."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if depth is None else HistoryPolicy.KEEP_LAST,
        depth=depth or 1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


def foreign_message(ty, run_id: str, n: int):
    """A well-formed message of type `ty` from another run."""
    msg = ty()
    msg.run_id = run_id
    msg.iteration = n
    if ty is m.ContextBatch:
        msg.dim = 2
        msg.contexts = [0.0, 0.25]
    elif ty is m.EpisodeRequestBatch:
        msg.episodes = [0, 1]
        msg.attempts = [0, 0]
        msg.context_dim = 2
        msg.theta_dim = 14
        msg.contexts = [0.0, 0.25] * 2
        msg.thetas = [0.0] * 28
    elif ty is m.EpisodeResultBatch:
        msg.episodes = [0, 1]
        msg.rewards = [-1.0, -1.0]
        msg.successes = [False, False]
        msg.worker = "/foreign/rclpy"
    elif ty is m.EpisodeRetry:
        msg.episodes = [0]
    elif ty is m.ContextDistribution:
        msg.dim = 2
        msg.mean = [0.0, 0.25]
        msg.covariance = [1.0, 0.0, 0.0, 0.001]
    elif ty is m.Policy:
        msg.features = "linear"
    elif ty is m.IterationSummary:
        msg.iterations = n + 1
        msg.algorithm = "sprl"
    return msg


def leading_run_id(data: bytes) -> str | None:
    """The `string run_id` every sprl_msgs message starts with (after the 4-byte CDR header)."""
    if len(data) < 8 or data[:2] not in (b"\x00\x01", b"\x00\x00"):
        return None
    (n,) = struct.unpack("<I" if data[1] == 1 else ">I", data[4:8])
    return data[8 : 8 + n - 1].decode("utf-8", "replace") if n > 0 else None


class Listener:
    def __init__(self, node, args):
        self.node = node
        self.args = args
        self.out = pathlib.Path(args.out)
        self.files = {}
        self.received = {}
        self.bytes = {}
        self.publishers_seen = {}
        self.graph_publishers = {}
        self.foreign = {}
        self.subs = {}
        self.pubs = {}
        self.sent = {}
        self.subscriptions_seen = {}
        self.done_at = None
        self.last_sample = time.monotonic()
        self.failure = None
        ns = args.namespace.rstrip("/")
        for name, ty, transient, writer_depth in TOPICS:
            depth = None if args.depth == 0 else max(writer_depth, args.depth)
            topic = f"{ns}/{name}"
            self.files[topic] = open(self.out / f"{name}.bin", "wb")
            self.received[topic] = 0
            self.bytes[topic] = 0
            self.publishers_seen[topic] = 0
            self.graph_publishers[topic] = 0
            self.foreign[topic] = 0
            self.subs[topic] = node.create_subscription(
                ty, topic, self.callback(topic, ty), qos(transient, depth), raw=True
            )
            if args.publish and ty not in NO_RUN_ID:
                self.pubs[topic] = (node.create_publisher(ty, topic, qos(transient, 64)), ty)
                self.sent[topic] = 0
                self.subscriptions_seen[topic] = 0

    def callback(self, topic, ty):
        def on_sample(data: bytes) -> None:
            if ty in NO_RUN_ID:
                try:
                    decoded = deserialize_message(data, ty)
                    if any(mk.header.frame_id != "map" for mk in decoded.markers):
                        self.failure = f"{topic}: a marker outside the frame map"
                except Exception as e:  # noqa: BLE001 - any decoding failure is the finding
                    self.failure = f"{topic}: rclpy could not decode a sample: {e}"
            elif self.args.run_id and leading_run_id(data) != self.args.run_id:
                self.foreign[topic] += 1
                return
            self.files[topic].write(struct.pack("<I", len(data)))
            self.files[topic].write(data)
            self.received[topic] += 1
            self.last_sample = time.monotonic()
            self.bytes[topic] += len(data)
            if ty is m.IterationSummary and self.args.run_id and self.done_at is None:
                s = deserialize_message(data, m.IterationSummary)
                if s.run_id == self.args.run_id and s.iteration + 1 >= self.args.iterations:
                    self.done_at = time.monotonic()

        return on_sample

    def poll_counts(self) -> None:
        for topic, sub in self.subs.items():
            self.publishers_seen[topic] = max(self.publishers_seen[topic], sub.get_publisher_count())
            self.graph_publishers[topic] = max(
                self.graph_publishers[topic], len(self.node.get_publishers_info_by_topic(topic))
            )
        for topic, (pub, _) in self.pubs.items():
            self.subscriptions_seen[topic] = max(
                self.subscriptions_seen[topic], pub.get_subscription_count()
            )

    def publish_foreign(self) -> None:
        for topic, (pub, ty) in self.pubs.items():
            pub.publish(foreign_message(ty, self.args.publish, self.sent[topic]))
            self.sent[topic] += 1

    def report(self) -> dict:
        for f in self.files.values():
            f.close()
        return {
            "ok": self.failure is None,
            "failure": self.failure,
            "topics": {
                t: {
                    "received": self.received[t],
                    "bytes": self.bytes[t],
                    "foreign": self.foreign[t],
                    "publishers": self.publishers_seen[t],
                    "graph_publishers": self.graph_publishers[t],
                }
                for t in self.subs
            },
            "published": {
                t: {"sent": self.sent[t], "subscriptions": self.subscriptions_seen[t]} for t in self.pubs
            },
        }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--namespace", default="/sprl")
    parser.add_argument("--node", default="rclpy_subscriber")
    parser.add_argument("--node-namespace", default="/tools")
    parser.add_argument("--run-id")
    parser.add_argument("--iterations", type=int)
    parser.add_argument("--publish", metavar="FOREIGN_RUN_ID")
    parser.add_argument("--publish-period", type=float, default=0.05)
    parser.add_argument("--linger", type=float, default=2.0)
    parser.add_argument("--depth", type=int, default=READER_DEPTH)
    parser.add_argument("--timeout", type=float, default=600.0)
    args = parser.parse_args()
    if (args.run_id is None) != (args.iterations is None):
        parser.error("--run-id and --iterations go together")
    os.makedirs(args.out, exist_ok=True)

    stop = {"signal": None}

    def on_signal(number, _frame):
        stop["signal"] = number

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(args.node, namespace=args.node_namespace)
    listener = Listener(node, args)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print("rclpy_subscriber: ready", flush=True)
    started = time.monotonic()
    last_publish = 0.0
    last_counts = 0.0
    while True:
        executor.spin_once(timeout_sec=0.01)
        now = time.monotonic()
        # Not every sample: asking rmw for the counts costs as much as taking one.
        if now - last_counts >= 0.5:
            listener.poll_counts()
            last_counts = now
        if args.publish and now - last_publish >= args.publish_period:
            listener.publish_foreign()
            last_publish = now
        if stop["signal"] is not None:
            break
        if listener.done_at is not None and now - max(listener.done_at, listener.last_sample) >= args.linger:
            break
        if now - started > args.timeout:
            if args.run_id:
                listener.failure = f"no last summary of {args.run_id} within {args.timeout} s"
            break
    listener.poll_counts()
    report = listener.report()
    (pathlib.Path(args.out) / "report.json").write_text(json.dumps(report, indent=1))
    print("rclpy_subscriber:", json.dumps(report), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())

"""Decode every MarkerArray of a bag recorded by `sprl train` with readers nobody here wrote, with
the schema stored in the bag, and check the markers against the bag's other messages.

- Python `mcap` + `mcap-ros2-support`: each MCAP file, messages decoded from the stored ros2msg
  schema text; `rosbags`: the bag directory, types parsed from the stored definitions.
- Both decode every message of /sprl/markers to the same values.
- Every marker is in the frame `map` with a zero stamp, action ADD and a zero lifetime; the keys
  (ns, id) are the same in every array once the first evaluation has been traced.
- For a two-dimensional context space: the 1- and 2-sigma ellipses of the current distribution
  (the /sprl/context_distribution message of the same update) and of the target (the setting in
  the bag's custom data) lie on their sigma contours, mapped back from the drawn context view
  (whose outline is the context box).
- Five traced trajectories; the gate's start at its start state (0, 5); for the arm, each with
  a posture marker (the link origins and the grip point).

Usage: python tests/python/markers_check.py <bag>   (prints a JSON line; exit 0 only if all pass)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

MARKERS = "/sprl/markers"
DISTRIBUTION = "/sprl/context_distribution"
FAILURES: list[str] = []


def check(ok: bool, what: str) -> None:
    if not ok:
        FAILURES.append(what)


def plain(marker) -> dict:
    """The checked fields of a decoded marker (either library's objects)."""
    return {
        "frame": str(marker.header.frame_id),
        "stamp": (int(marker.header.stamp.sec), int(marker.header.stamp.nanosec)),
        "ns": str(marker.ns),
        "id": int(marker.id),
        "type": int(marker.type),
        "action": int(marker.action),
        "lifetime": (int(marker.lifetime.sec), int(marker.lifetime.nanosec)),
        "points": [(float(p.x), float(p.y), float(p.z)) for p in marker.points],
        "position": (
            float(marker.pose.position.x),
            float(marker.pose.position.y),
            float(marker.pose.position.z),
        ),
        "text": str(marker.text),
    }


def with_mcap(bag: Path) -> tuple[list[list[dict]], list[dict]]:
    arrays, distributions = [], []
    for path in sorted(bag.glob("*.mcap")):
        with path.open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for schema, channel, _, decoded in reader.iter_decoded_messages(
                topics=[MARKERS, DISTRIBUTION], log_time_order=True
            ):
                if channel.topic == MARKERS:
                    check(schema.name == "visualization_msgs/msg/MarkerArray", f"schema {schema.name}")
                    check(schema.encoding == "ros2msg", f"schema encoding {schema.encoding}")
                    arrays.append([plain(m) for m in decoded.markers])
                else:
                    distributions.append(
                        {"mean": list(decoded.mean), "covariance": list(decoded.covariance)}
                    )
    return arrays, distributions


def with_rosbags(bag: Path) -> list[list[dict]]:
    typestore = get_typestore(Stores.EMPTY)
    arrays = []
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == MARKERS]
        check(len(conns) == 1, f"rosbags: {len(conns)} connections of {MARKERS}")
        types = {}
        for conn in conns:
            types.update(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        typestore.register(types)
        for conn, _, raw in reader.messages(connections=conns):
            msg = typestore.deserialize_cdr(raw, conn.msgtype)
            arrays.append([plain(m) for m in msg.markers])
    return arrays


def mahalanobis(p, mean, cov) -> float:
    a, b, c, d = cov
    det = a * d - b * c
    x, y = p[0] - mean[0], p[1] - mean[1]
    return (d * x * x - (b + c) * x * y + a * y * y) / det


def main() -> int:
    bag = Path(sys.argv[1])
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    custom = metadata["custom_data"]
    setting = yaml.safe_load(custom["sprl.setting"])
    context = setting["curriculum"]["ros__parameters"]["context"]
    env = setting["environment"]["ros__parameters"]["env"]
    # PyYAML (YAML 1.1) reads a float without a dot, `3e-06`, as a string.
    def floats(v):
        return [float(x) for x in v]

    lower, upper = floats(context["lower"]), floats(context["upper"])

    arrays, distributions = with_mcap(bag)
    other = with_rosbags(bag)
    check(len(arrays) > 0, "no marker arrays")
    check(arrays == other, "mcap and rosbags decode the markers differently")
    check(len(arrays) == len(distributions), f"{len(arrays)} arrays, {len(distributions)} distributions")

    keys_after_eval = None
    worst = 0.0
    traced = 0
    for k, markers in enumerate(arrays):
        for m in markers:
            check(m["frame"] == "map", f"array {k}: frame {m['frame']}")
            check(m["stamp"] == (0, 0), f"array {k}: stamp {m['stamp']}")
            check(m["action"] == 0 and m["lifetime"] == (0, 0), f"array {k}: action/lifetime")
        by = {(m["ns"], m["id"]): m for m in markers}
        check(len(by) == len(markers), f"array {k}: a key twice")
        if any(ns == "eval_trajectories" for ns, _ in by):
            keys = sorted(by)
            if keys_after_eval is None:
                keys_after_eval = keys
            check(keys == keys_after_eval, f"array {k}: keys changed")
        if len(lower) == 2:
            outline = by[("context_space", 0)]["points"]
            (x0, y0, _), (x1, y1, _) = outline[0], outline[2]

            def to_context(p):
                return (
                    lower[0] + (p[0] - x0) / (x1 - x0) * (upper[0] - lower[0]),
                    lower[1] + (p[1] - y0) / (y1 - y0) * (upper[1] - lower[1]),
                )

            current = distributions[k]
            target = (floats(context["target_mean"]), floats(context["target_covariance"]))
            for eid, (mean, cov, sigma) in enumerate(
                [
                    (current["mean"], current["covariance"], 1.0),
                    (current["mean"], current["covariance"], 2.0),
                    (target[0], target[1], 1.0),
                    (target[0], target[1], 2.0),
                ]
            ):
                points = by[("context_ellipses", eid)]["points"]
                check(len(points) == 65, f"array {k}: ellipse {eid} has {len(points)} points")
                for p in points:
                    rel = abs(mahalanobis(to_context(p), mean, cov) - sigma**2) / sigma**2
                    worst = max(worst, rel)
        paths = [m for m in markers if m["ns"] == "eval_trajectories"]
        arms = {m["id"]: m for m in markers if m["ns"] == "eval_arm"}
        traced = max(traced, len(paths))
        for path in paths:
            check(len(path["points"]) > 1, f"array {k}: an empty trajectory")
            if env == "gate":
                check(path["points"][0] == (0.0, 5.0, 0.0), f"array {k}: gate start {path['points'][0]}")
            else:
                arm = arms.get(path["id"])
                check(arm is not None and len(arm["points"]) >= 8, f"array {k}: no arm posture")
    check(worst < 1e-6, f"ellipse points off their contour by {worst:.3e} (relative)")
    check(traced == 5, f"{traced} traced trajectories, want 5")
    print(
        json.dumps(
            {
                "arrays": len(arrays),
                "markers_per_array": len(arrays[-1]) if arrays else 0,
                "worst_contour_error": worst,
                "failures": FAILURES[:20],
            }
        )
    )
    return 0 if not FAILURES else 1


if __name__ == "__main__":
    sys.exit(main())

"""An rclpy node (rmw_fastrtps_cpp) that looks at the sprl graph as ROS 2 tools do.

Used by tests/ros2_citizen.rs. Usage (the domain from ROS_DOMAIN_ID):

  rclpy_graph_info.py graph NODE TOPICS TIMEOUT [FOREIGN_TOPIC]
      Polls the graph information (the rclpy calls behind `ros2 node info`, `ros2 topic info
      -v`) and listens on /rosout until node NODE (fully qualified) lists every topic of
      TOPICS (comma-separated) as a publisher or subscription, every endpoint of those topics
      belongs to a node, and /rosout has a record of every node of NODE's namespace; then
      prints one JSON line with what it saw and exits. With FOREIGN_TOPIC it publishes an
      EpisodeResultBatch of a foreign run there twice a second (the update node rejects it with a
      warning). After TIMEOUT seconds it prints what it has.
  rclpy_graph_info.py bag DIR
      Prints the type hashes of a bag: metadata.yaml's per topic and the MCAP channels'
      `topic_type_hash`.
"""

import json
import sys
import time
from pathlib import Path

BARE = "_CREATED_BY_BARE_DDS_APP_"


def graph(node_fqn, topics, timeout, foreign_topic):
    import rclpy
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                           ReliabilityPolicy)
    from rcl_interfaces.msg import Log

    namespace, _, name = node_fqn.rpartition("/")
    namespace = namespace or "/"
    rclpy.init()
    probe = rclpy.create_node("citizen_probe")
    records = []
    rosout_qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL,
                            history=HistoryPolicy.KEEP_LAST, depth=1000)
    probe.create_subscription(
        Log, "/rosout",
        lambda m: records.append({"name": m.name, "level": int(m.level), "msg": m.msg,
                                  "file": m.file, "line": int(m.line)}),
        rosout_qos)
    foreign = None
    if foreign_topic:
        from sprl_msgs.msg import EpisodeResultBatch
        foreign = probe.create_publisher(
            EpisodeResultBatch, foreign_topic,
            QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE,
                       history=HistoryPolicy.KEEP_LAST, depth=10))

    def snapshot():
        nodes = sorted(ns.rstrip("/") + "/" + n
                       for n, ns in probe.get_node_names_and_namespaces())
        by_node = {}
        for fqn in nodes:
            if not fqn.startswith(namespace.rstrip("/") + "/"):
                continue
            ns, _, n = fqn.rpartition("/")
            try:
                pubs = probe.get_publisher_names_and_types_by_node(n, ns or "/")
                subs = probe.get_subscriber_names_and_types_by_node(n, ns or "/")
            except Exception as e:  # the node left meanwhile
                by_node[fqn] = {"error": str(e)}
                continue
            by_node[fqn] = {"publishers": sorted([t, list(ty)] for t, ty in pubs),
                            "subscriptions": sorted([t, list(ty)] for t, ty in subs)}
        endpoints = {}
        for t in topics:
            def info(e):
                return {"node": e.node_namespace.rstrip("/") + "/" + e.node_name,
                        "type": e.topic_type,
                        "type_hash": str(getattr(e, "topic_type_hash", ""))}
            endpoints[t] = {
                "publishers": [info(e) for e in probe.get_publishers_info_by_topic(t)],
                "subscriptions": [info(e) for e in probe.get_subscriptions_info_by_topic(t)],
            }
        return {"nodes": nodes, "by_node": by_node, "endpoints": endpoints,
                "rosout": list(records)}

    def complete(s):
        mine = s["by_node"].get(node_fqn, {})
        listed = {t for t, _ in mine.get("publishers", []) + mine.get("subscriptions", [])}
        if not set(topics) <= listed:
            return False
        for e in s["endpoints"].values():
            if any(x["node"].endswith(BARE) for x in e["publishers"] + e["subscriptions"]):
                return False
        names = {r["name"] for r in s["rosout"]}
        ours = [n for n in s["nodes"] if n in s["by_node"]]
        wanted = {n.lstrip("/").replace("/", ".") for n in ours}
        if not wanted <= names:
            return False
        if foreign is not None and not any(r["level"] == 30 and "foreign-run" in r["msg"]
                                           for r in s["rosout"]):
            return False
        return True

    start = time.monotonic()
    last_poll = 0.0
    last_foreign = 0.0
    state = None
    while time.monotonic() - start < timeout:
        rclpy.spin_once(probe, timeout_sec=0.05)
        now = time.monotonic()
        if foreign is not None and now - last_foreign > 0.5:
            last_foreign = now
            m = EpisodeResultBatch()
            m.run_id = "foreign-run"
            m.iteration = 0
            m.episodes = [0]
            m.rewards = [0.0]
            m.successes = [False]
            m.worker = "/citizen_probe"
            foreign.publish(m)
        if now - last_poll > 1.0:
            last_poll = now
            state = snapshot()
            if complete(state):
                state["complete"] = True
                break
    if state is None:
        state = snapshot()
    state.setdefault("complete", False)
    state["seconds"] = round(time.monotonic() - start, 1)
    print(json.dumps(state), flush=True)
    probe.destroy_node()
    rclpy.shutdown()


def bag(directory):
    import yaml
    from mcap.reader import make_reader
    d = Path(directory)
    meta = yaml.safe_load((d / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    out = {"metadata": {t["topic_metadata"]["name"]:
                        [t["topic_metadata"]["type"], t["topic_metadata"]["type_description_hash"]]
                        for t in meta["topics_with_message_count"]},
           "channels": {}}
    for f in meta["relative_file_paths"]:
        with open(d / f, "rb") as stream:
            summary = make_reader(stream).get_summary()
            for c in summary.channels.values():
                schema = summary.schemas[c.schema_id]
                out["channels"].setdefault(c.topic, []).append(
                    [schema.name, c.metadata.get("topic_type_hash", "")])
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    if sys.argv[1] == "graph":
        graph(sys.argv[2], sys.argv[3].split(","), float(sys.argv[4]),
              sys.argv[5] if len(sys.argv) > 5 else None)
    elif sys.argv[1] == "bag":
        bag(sys.argv[2])
    else:
        sys.exit(f"unknown mode {sys.argv[1]!r}")

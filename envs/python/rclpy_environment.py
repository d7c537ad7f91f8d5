#!/usr/bin/env python3
"""An sprl environment node in rclpy: serves the graph's episode requests as the Rust
`environment` node does (nodes/src/graph.rs, `run_environment`). It is the template for your own
simulator or robot: the ROS plumbing is this file; the simulation is `gate.py` beside it, and
`SIMULATIONS` below says which class serves which `env` parameter.

Run it as any ROS 2 node, with the same names, parameters and parameter file as the Rust node:

    python3 envs/python/rclpy_environment.py --ros-args \\
        --params-file launch_scripts/params/gate-precision.yaml \\
        -p seed:=1 -p run_id:=gate-precision-seed1 -r __node:=environment_0 \\
        [-p worker_index:=0 -p workers:=1] [-p noise_std:=0.0] [-r __ns:=/sprl]

with `sprl_msgs` importable (a colcon workspace sourced, or the install dir on PYTHONPATH, see
the README) and any RMW (tested with rmw_fastrtps_cpp).

# The protocol (msgs/msg/*.msg say the same per field)

Topics, relative to the node's namespace (`/sprl` unless `-r __ns:=` says otherwise):
- `episode_requests` (sprl_msgs/EpisodeRequest; subscribed): one per episode from the policy
  node: `run_id`, `iteration` (negative for the pre-fill iterations), `episode`, `context`
  (c_j), `theta` (the controller parameters), `attempt` (0 for the first request, counting up
  for each repetition).
- `episode_results` (sprl_msgs/EpisodeResult; published): `run_id`, `iteration` and `episode`
  of the request, `reward` (the return r(theta, c)), `success`, and `worker`: this node's fully
  qualified name (`/sprl/environment_0`), for diagnostics only.
- `summary` (sprl_msgs/IterationSummary; subscribed): the node stops once the summary of the
  run's last iteration (`iteration + 1 >= iterations`) arrives.
QoS (nodes/src/transport/topics.rs): requests and results reliable, volatile, keep last 4096; the
summary reliable, transient local, keep last 1. A reliable reader does not match a best-effort
writer, nor a transient-local reader a volatile writer: keep these profiles.

Sharing and retries: environment node `worker_index` of `workers` serves the first requests
(`attempt == 0`) of the episodes with `episode % workers == worker_index`, and every repeated
request (`attempt > 0`). The update node waits `episode_timeout` seconds for an iteration, then
publishes the missing episodes on `episode_retries`; the policy node repeats their requests with
a higher `attempt`, and whichever environment node is alive serves them. Results are keyed by
(run_id, iteration, episode); the update node ignores duplicates, so serving a request twice is
harmless. A result must therefore depend only on the request (and the run's seed), never on
which node serves it or when: the noise of an episode comes from a stream keyed by
(seed, iteration, episode).

Checks: a request of another run, or with a context or theta of the wrong length or with a
non-finite value, is rejected with a warning naming the field and served by nobody (the update
node then asks again and, after `max_retries`, stops the run). An episode the simulation cannot
finish (a NaN reward) stops the node with an error naming the iteration and episode, as the
Rust node does.

Start-up: before serving, the node waits (at most `discovery_timeout` seconds) until every node
named in `wait_for_nodes` (the update node; add each recorder) has a subscription to its results
that its publisher matched: a volatile result published before a subscription matched is lost
to it. The nodes are found by name in the ROS graph, so a user's tool subscribed to the results
never stands in for one of them.

# Parameters (ROS 2 parameters; `ros2 param list /sprl/environment_0` shows them)

- `seed` (1), `run_id` (required: the id the graph's messages carry; the Rust nodes default to
  `<setting>-<algorithm>-seed<seed>`, so give every node the same `-p run_id:=...`),
  `worker_index` (0), `workers` (1), `wait_for_nodes` (`[update]`: names relative to the
  node's namespace, or absolute), `discovery_timeout` (10.0 s),
  `max_seconds` (0: no limit; else the node fails after that long without the last summary).
- The simulation's parameters: the `environment` section of the setting. As with the Rust
  nodes, the first `--params-file` is the whole setting file and its `environment` section is
  read whatever the node's name; without one, `-p setting:=NAME` names a file of
  `launch_scripts/params/` (default gate-precision). `-p name:=value` then overrides a value
  (`-p noise_std:=0.0`), and so does the section-prefixed form the graph's launchers pass to
  every node (`-p environment.noise_std:=0.0`), which wins. Rules for other sections
  (`-p update.iterations:=20`) are for other nodes and ignored here.
Every value is checked before the node joins the graph; a bad one stops it with exit code 2 and
a message naming the parameter and the value.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import yaml

import gate

# The simulations this node can serve, by the `env` parameter of the setting's `environment`
# section. Add yours here: a class built from the section's values (a dict; parameters not set
# are left out) that raises ValueError naming a bad one, with `PARAMETERS` (the names it
# knows), `context_dim`, `theta_dim`, `rng(seed, iteration, episode)` and
# `rollout(context, theta, rng) -> (reward, success)`.
SIMULATIONS = {"gate": gate.Gate}

# The node's own parameters (the Rust node's, nodes/src/graph.rs `own_parameters`), with
# defaults.
NODE_PARAMETERS = {
    "seed": 1,
    "run_id": "",
    "setting": "gate-precision",
    "max_seconds": 0.0,
    "wait_for_nodes": ["update"],
    "discovery_timeout": 10.0,
    "worker_index": 0,
    "workers": 1,
}
DEFAULT_NAME = "environment"
DEFAULT_NAMESPACE = "/sprl"
SECTION = "environment"
EPISODE_HISTORY = 4096
SETTINGS_DIR = Path(__file__).resolve().parents[2] / "launch_scripts" / "params"


class StartupError(Exception):
    """A bad parameter: the message names it, its value and where it came from."""


# ---------------------------------------------------------------------------------------------
# Parameters: where the setting comes from (no ROS needed, testable alone).


def ros_rules(argv: list[str]) -> tuple[list[str], list[tuple[str, str]]]:
    """The `--params-file` paths and the `-p name:=value` rules of the ROS arguments in argv (the
    segments after each `--ros-args`, up to `--`)."""
    files, rules = [], []
    inside = False
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == "--ros-args":
            inside = True
        elif a == "--":
            inside = False
        elif inside and a == "--params-file" and i + 1 < len(argv):
            files.append(argv[i + 1])
            i += 1
        elif inside and a in ("-p", "--param") and i + 1 < len(argv):
            name, sep, value = argv[i + 1].partition(":=")
            if sep:
                rules.append((name, value))
            i += 1
        i += 1
    return files, rules


def setting_section(files: list[str], setting: str, rules: list[tuple[str, str]]) -> tuple[dict, str]:
    """The `environment` section of the setting (first params file, else the built-in file named
    `setting`) with the `-p environment.name:=value` rules applied, and where it came from."""
    path = Path(files[0]) if files else SETTINGS_DIR / f"{setting}.yaml"
    if not files and not path.is_file():
        known = ", ".join(sorted(p.stem for p in SETTINGS_DIR.glob("*.yaml")))
        raise StartupError(f"parameter `setting` = {setting!r}: no file {path} (known: {known})")
    try:
        with open(path) as f:
            text = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as e:
        raise StartupError(f"reading the setting {path}: {e}") from e
    try:
        section = dict(text[SECTION]["ros__parameters"])
    except (KeyError, TypeError):
        raise StartupError(f"{path}: no `{SECTION}: ros__parameters:` section") from None
    for name, value in rules:
        if name.startswith(SECTION + "."):
            try:
                section[name[len(SECTION) + 1 :]] = yaml.safe_load(value)
            except yaml.YAMLError as e:
                raise StartupError(f"-p {name}:={value}: not a YAML value: {e}") from e
    return section, str(path)


def integer(name: str, value, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise StartupError(f"parameter `{name}` = {value!r}: expected an integer >= {minimum}")
    return value


def number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise StartupError(f"parameter `{name}` = {value!r}: expected a finite number")
    return float(value)


# ---------------------------------------------------------------------------------------------
# The ROS node.


def main(argv: list[str]) -> int:
    import rclpy
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sprl_msgs.msg import EpisodeRequest, EpisodeResult, IterationSummary

    rclpy.init(args=argv)
    node = Node(DEFAULT_NAME, namespace=DEFAULT_NAMESPACE)
    log = node.get_logger()
    try:
        # Every parameter is dynamically typed, so that `-p discovery_timeout:=5` (an integer)
        # is accepted as the Rust nodes accept it; the checks below name a wrong type.
        any_type = ParameterDescriptor(dynamic_typing=True)

        def declare(name, default):
            return node.declare_parameter(name, default, any_type).value

        own = {name: declare(name, default) for name, default in NODE_PARAMETERS.items()}
        files, rules = ros_rules(argv)
        section, source = setting_section(files, str(own["setting"]), rules)
        env_kind = section.get("env")
        if env_kind not in SIMULATIONS:
            raise StartupError(
                f"{source}: environment parameter `env` = {env_kind!r}: this node serves "
                f"{sorted(SIMULATIONS)}"
            )
        # The section's values, and every other parameter the simulation knows as "not set"
        # (so that `-p kappa:=50` reaches it and `ros2 param list` shows it).
        cls = SIMULATIONS[env_kind]
        names = list(section) + [n for n in getattr(cls, "PARAMETERS", ()) if n not in section]
        values = {name: declare(name, section.get(name)) for name in names}
        # Section-prefixed rules win over plain ones, as the last word of the command line.
        prefixed = [(n[len(SECTION) + 1 :], section[n[len(SECTION) + 1 :]]) for n, _ in rules if n.startswith(SECTION + ".")]
        if prefixed:
            node.set_parameters([Parameter(n, value=v) for n, v in prefixed])
            values.update(prefixed)
        values = {name: v for name, v in values.items() if v is not None}
        try:
            simulation = cls(values)
        except ValueError as e:
            raise StartupError(f"{e} (setting {source})") from e

        seed = integer("seed", own["seed"])
        run_id = own["run_id"]
        if not isinstance(run_id, str) or not run_id:
            raise StartupError(
                f"parameter `run_id` = {run_id!r}: give the run id every node of the graph "
                "uses (-p run_id:=...)"
            )
        workers = max(1, integer("workers", own["workers"]))
        index = integer("worker_index", own["worker_index"])
        if index >= workers:
            raise StartupError(f"parameter `worker_index` = {index}: must be below workers = {workers}")
        wanted = own["wait_for_nodes"]
        if not isinstance(wanted, list) or not all(isinstance(n, str) and n for n in wanted):
            raise StartupError(
                f"parameter `wait_for_nodes` = {wanted!r}: give a list of node names "
                "(-p 'wait_for_nodes:=[update, recorder]')"
            )
        namespace = node.get_namespace().rstrip("/")
        wanted = sorted({n if n.startswith("/") else f"{namespace}/{n}" for n in wanted})
        discovery = number("discovery_timeout", own["discovery_timeout"])
        max_seconds = number("max_seconds", own["max_seconds"])
    except StartupError as e:
        log.error(f"{SECTION}: {e}")
        node.destroy_node()
        rclpy.try_shutdown()
        return 2

    per_episode = QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST,
        depth=EPISODE_HISTORY,
    )
    latched = QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
    )
    worker = node.get_fully_qualified_name()
    state = {"finished": False, "served": 0, "error": None}
    results = node.create_publisher(EpisodeResult, "episode_results", per_episode)
    requests_topic = node.resolve_topic_name("episode_requests")

    def reject(m, field: str, reason: str) -> None:
        log.warning(
            f"{requests_topic}: rejected EpisodeRequest (iteration {m.iteration}, episode "
            f"{m.episode}): field `{field}` {reason}"
        )

    def on_request(m: EpisodeRequest) -> None:
        if state["finished"] or state["error"] is not None:
            return
        if m.attempt == 0 and m.episode % workers != index:
            return
        if m.run_id != run_id:
            return reject(m, "run_id", f"is {m.run_id!r}, not this run's {run_id!r}")
        context, theta = list(m.context), list(m.theta)
        for field, v, n in (("context", context, simulation.context_dim), ("theta", theta, simulation.theta_dim)):
            if len(v) != n:
                return reject(m, field, f"has {len(v)} values, expected {n}")
            bad = next((i for i, x in enumerate(v) if not math.isfinite(x)), None)
            if bad is not None:
                return reject(m, f"{field}[{bad}]", f"is {v[bad]}, not a finite number")
        try:
            rng = simulation.rng(seed, m.iteration, m.episode)
            reward, success = simulation.rollout(context, theta, rng)
        except ValueError as e:
            state["error"] = f"iteration {m.iteration} episode {m.episode}: {e}"
            return
        results.publish(
            EpisodeResult(
                run_id=run_id,
                iteration=m.iteration,
                episode=m.episode,
                reward=float(reward),
                success=bool(success),
                worker=worker,
            )
        )
        state["served"] += 1

    def on_summary(s: IterationSummary) -> None:
        if s.run_id == run_id and s.iteration + 1 >= s.iterations:
            state["finished"] = True

    node.create_subscription(EpisodeRequest, "episode_requests", on_request, per_episode)
    node.create_subscription(IterationSummary, "summary", on_summary, latched)
    log.info(f"{worker}: joined domain {os.environ.get('ROS_DOMAIN_ID', '0')}, run {run_id!r}, seed {seed}, worker {index} of {workers}, setting {source}")

    def missing_readers() -> list[str]:
        """The nodes of `wait_for_nodes` without a subscription to the results; all of them
        while the publisher has matched fewer subscriptions than there are such nodes."""
        have = {
            f"{i.node_namespace.rstrip('/')}/{i.node_name}"
            for i in node.get_subscriptions_info_by_topic(results.topic_name)
        }
        missing = [n for n in wanted if n not in have]
        if not missing and results.get_subscription_count() < len(wanted):
            return wanted
        return missing

    started = time.monotonic()
    while missing := missing_readers():
        if time.monotonic() - started > discovery:
            log.warning(
                f"no subscription to {results.topic_name} of {', '.join(missing)} after "
                f"{discovery} s; publishing anyway (retries fill gaps)"
            )
            break
        time.sleep(0.02)
    log.info(f"serving {requests_topic}")

    code = 0
    try:
        while not state["finished"]:
            rclpy.spin_once(node, timeout_sec=0.05)
            if state["error"] is not None:
                log.error(f"{SECTION}: {state['error']}")
                code = 1
                break
            if max_seconds > 0 and time.monotonic() - started > max_seconds:
                log.error(f"{SECTION}: gave up after {max_seconds} s without seeing the run's last summary")
                code = 1
                break
    except KeyboardInterrupt:
        log.warning(f"{SECTION}: stopped on request before the run's last summary")
        code = 130
    if code == 0:
        log.info(f"run finished (served={state['served']})")
    node.destroy_node()
    rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv))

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
- `episode_requests` (sprl_msgs/EpisodeRequestBatch; subscribed): one batch per iteration from
  the policy node with every episode of it, and after a retry one with the episodes asked for
  again: `run_id`, `iteration` (negative for the pre-fill iterations), `episodes` (the episode
  indices j, ascending), `attempts` (per episode: 0 for its first request, counting up for each
  repetition), `context_dim`, `theta_dim`, `contexts` (the c_j, row-major: the k-th listed
  episode's at [k*context_dim, (k+1)*context_dim)) and `thetas` (the controller parameters,
  row-major likewise).
- `episode_results` (sprl_msgs/EpisodeResultBatch; published): one batch per request batch
  this node executed episodes of, none for a batch it executed none of: `run_id` and
  `iteration` of the request, `episodes` (those it executed, ascending), per episode `rewards`
  (the return r(theta, c)) and `successes`, and `worker`: this node's fully qualified name
  (`/sprl/environment_0`), for diagnostics only.
- `summary` (sprl_msgs/IterationSummary; subscribed): the node stops once the summary of the
  run's last iteration (`iteration + 1 >= iterations`) arrives.
QoS (nodes/src/transport/topics.rs): requests and results reliable, volatile, keep last 4096; the
summary reliable, transient local, keep last 1. A reliable reader does not match a best-effort
writer, nor a transient-local reader a volatile writer: keep these profiles.

Sharing and retries: environment node `worker_index` of `workers` executes, of every request
batch, the first requests (`attempt == 0`) of the episodes with `episode % workers ==
worker_index`, and every repeated request (`attempt > 0`). The update node waits
`episode_timeout` seconds for an iteration, then publishes the missing episodes on
`episode_retries`; the policy node repeats their requests in a batch with a higher `attempt`,
and whichever environment node is alive serves them. Results are keyed by (run_id, iteration,
episode); the update node ignores duplicates, so serving a request twice is harmless. A result
must therefore depend only on the request (and the run's seed), never on which node serves it
or when: the noise of an episode comes from a stream keyed by (seed, iteration, episode).

Checks: a request batch of another run, or whose fields do not agree (`attempts` not one per
episode, `context_dim`/`theta_dim` not the simulation's, `contexts`/`thetas` not
episodes x dim values, episodes not ascending) or with a non-finite value, is rejected whole
with a warning naming the topic, the field and its value, and served by nobody (the update node
then asks again and, after `max_retries`, stops the run). An episode the simulation cannot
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
# Request batches (no ROS needed: any object with the message's fields will do).


class Rejected(Exception):
    """A malformed request batch: the field and what is wrong with it (its value)."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"field `{field}` {reason}")
        self.field = field
        self.reason = reason


def batch_requests(m, run_id: str, context_dim: int, theta_dim: int) -> list[tuple[int, int, list, list]]:
    """The (episode, attempt, context, theta) of every episode of an EpisodeRequestBatch, in its
    order; raises Rejected naming the field if the batch is another run's, its lengths do not
    agree, its episodes are not ascending or a value is not finite."""
    if m.run_id != run_id:
        raise Rejected("run_id", f"is {m.run_id!r}, not this run's {run_id!r}")
    for field, value, want in (("context_dim", m.context_dim, context_dim), ("theta_dim", m.theta_dim, theta_dim)):
        if value != want:
            raise Rejected(field, f"is {value}, expected {want}")
    episodes, attempts = list(m.episodes), list(m.attempts)
    n = len(episodes)
    contexts, thetas = list(m.contexts), list(m.thetas)
    for field, values, want in (
        ("attempts", attempts, n),
        ("contexts", contexts, n * context_dim),
        ("thetas", thetas, n * theta_dim),
    ):
        if len(values) != want:
            raise Rejected(field, f"has {len(values)} values, expected {want} ({n} episodes)")
    for k in range(1, n):
        if episodes[k] <= episodes[k - 1]:
            raise Rejected(
                f"episodes[{k}]", f"is {episodes[k]} after {episodes[k - 1]}, the episodes must be ascending"
            )
    for field, values, dim in (("contexts", contexts, context_dim), ("thetas", thetas, theta_dim)):
        bad = next((i for i, x in enumerate(values) if not math.isfinite(x)), None)
        if bad is not None:
            raise Rejected(
                f"{field}[{bad}]", f"is {values[bad]} (episode {episodes[bad // dim]}), not a finite number"
            )
    return [
        (
            int(episodes[k]),
            int(attempts[k]),
            contexts[k * context_dim : (k + 1) * context_dim],
            thetas[k * theta_dim : (k + 1) * theta_dim],
        )
        for k in range(n)
    ]


def mine_to_serve(episode: int, attempt: int, index: int, workers: int) -> bool:
    """Whether node `index` of `workers` executes this request: its share of the first requests
    (`episode % workers == index`), and every repeated one."""
    return attempt > 0 or episode % workers == index


# ---------------------------------------------------------------------------------------------
# The ROS node.


def main(argv: list[str]) -> int:
    import rclpy
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sprl_msgs.msg import EpisodeRequestBatch, EpisodeResultBatch, IterationSummary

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

    # The profile of episode_requests and episode_results (the depth is the writers').
    episode_qos = QoSProfile(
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
    results = node.create_publisher(EpisodeResultBatch, "episode_results", episode_qos)
    requests_topic = node.resolve_topic_name("episode_requests")

    def on_request(m: EpisodeRequestBatch) -> None:
        if state["finished"] or state["error"] is not None:
            return
        try:
            requests = batch_requests(m, run_id, simulation.context_dim, simulation.theta_dim)
        except Rejected as e:
            log.warning(
                f"{requests_topic}: rejected EpisodeRequestBatch (iteration {m.iteration}): "
                f"field `{e.field}` {e.reason}"
            )
            return
        mine = [r for r in requests if mine_to_serve(r[0], r[1], index, workers)]
        if not mine:
            return
        episodes, rewards, successes = [], [], []
        for episode, _attempt, context, theta in mine:
            try:
                rng = simulation.rng(seed, m.iteration, episode)
                reward, success = simulation.rollout(context, theta, rng)
            except ValueError as e:
                state["error"] = f"iteration {m.iteration} episode {episode}: {e}"
                return
            episodes.append(episode)
            rewards.append(float(reward))
            successes.append(bool(success))
        results.publish(
            EpisodeResultBatch(
                run_id=run_id,
                iteration=m.iteration,
                episodes=episodes,
                rewards=rewards,
                successes=successes,
                worker=worker,
            )
        )
        state["served"] += len(episodes)

    def on_summary(s: IterationSummary) -> None:
        if s.run_id == run_id and s.iteration + 1 >= s.iterations:
            state["finished"] = True

    node.create_subscription(EpisodeRequestBatch, "episode_requests", on_request, episode_qos)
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

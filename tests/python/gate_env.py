"""A gate environment node in numpy (thesis 2.3 and 5.1) that serves the graph's episode
requests in place of the Rust environment node, over the PyPI `cyclonedds` package.

    python gate_env.py --params-file launch_scripts/params/gate-precision.yaml \
        --run-id RUN --seed 1 [--namespace /sprl] [--max-seconds 600]

Subscribes to <namespace>/episode_requests (EpisodeRequestBatch) and executes every episode of
every batch (it is the run's only environment node, so it serves first requests and retries
alike), publishes one EpisodeResultBatch per request batch on <namespace>/episode_results (and
stops when <namespace>/summary reports the run's last iteration). A batch of another run, one
whose lengths do not agree and one with a non-finite value are rejected whole, with a line on
stderr naming the field and its value. It reads the
`environment` section of the parameter file (reward thesis|authors, noise_std, steps, dt). Its
perturbations come from numpy's PCG64 seeded by (seed, iteration mod 2^64, episode), so its results do
not depend on how many nodes serve the run, but they are not the Rust node's bits.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np
import yaml

import sprl_dds

START = (0.0, 5.0)
DRIFT = (5.0, -1.0)
WALL_Y = 2.5
SWITCH_MARGIN = 0.01
SUCCESS_DISTANCE = 0.05
REWARD_FLOOR = -100.0


def rollout(context, theta, noise, steps, dt, reward_kind):
    """(reward, success) of one episode; `noise` is a (steps, 2) array of perturbations."""
    gate_x, half_width = context
    x, y = START
    cost = 0.0
    second = False
    for step in range(steps):
        if not second and y - WALL_Y < SWITCH_MARGIN:
            second = True
        t = theta[7:14] if second else theta[0:7]
        goal_y = 0.0 if second else WALL_Y
        ex, ey = t[6] - x, goal_y - y
        ax = t[0] * ex + t[1] * ey + t[4]
        ay = t[2] * ex + t[3] * ey + t[5]
        cost += ax * ax + ay * ay
        nx = x + dt * (ax + DRIFT[0] + noise[step, 0])
        ny = y + dt * (ay + DRIFT[1] + noise[step, 1])
        if not (math.isfinite(nx) and math.isfinite(ny) and math.isfinite(cost)):
            return REWARD_FLOOR if reward_kind == "thesis" else 0.0, False
        if y >= WALL_Y > ny:
            a = (WALL_Y - y) / (ny - y)
            cross = a * nx + (1.0 - a) * x
            if abs(cross - gate_x) > half_width:
                x, y = cross, WALL_Y
                break
        x, y = nx, ny
    distance = math.hypot(x, y)
    if reward_kind == "thesis":
        reward = max(REWARD_FLOOR, 100.0 * math.exp(-distance) - 1e-4 * cost)
    else:
        reward = 100.0 + max(REWARD_FLOOR, 10.0 * math.exp(-min(300.0, distance)) - 1e-4 * cost)
    return reward, distance < SUCCESS_DISTANCE


def batch_problem(req, run_id: str) -> tuple[str, str] | None:
    """(field, what is wrong with it) of a malformed EpisodeRequestBatch for the gate, or None."""
    if req.run_id != run_id:
        return "run_id", f"is {req.run_id!r}, not this run's {run_id!r}"
    if req.context_dim != 2:
        return "context_dim", f"is {req.context_dim}, expected 2"
    if req.theta_dim < 14:
        return "theta_dim", f"is {req.theta_dim}, expected at least 14"
    n = len(req.episodes)
    for field, values, want in (
        ("attempts", req.attempts, n),
        ("contexts", req.contexts, n * req.context_dim),
        ("thetas", req.thetas, n * req.theta_dim),
    ):
        if len(values) != want:
            return field, f"has {len(values)} values, expected {want} ({n} episodes)"
    for k in range(1, n):
        if req.episodes[k] <= req.episodes[k - 1]:
            return f"episodes[{k}]", f"is {req.episodes[k]} after {req.episodes[k - 1]}, the episodes must be ascending"
    for field, values in (("contexts", req.contexts), ("thetas", req.thetas)):
        bad = next((i for i, x in enumerate(values) if not math.isfinite(x)), None)
        if bad is not None:
            return f"{field}[{bad}]", f"is {values[bad]}, not a finite number"
    return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params-file", required=True)
    parser.add_argument("--run-id", required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--namespace", default="/sprl")
    parser.add_argument("--name", default="python_gate")
    parser.add_argument("--max-seconds", type=float, default=600.0)
    args = parser.parse_args()

    with open(args.params_file) as f:
        env = yaml.safe_load(f)["environment"]["ros__parameters"]
    if env.get("env") != "gate":
        print(f"gate_env.py serves the gate only, not {env.get('env')!r}", file=sys.stderr)
        return 2
    steps, dt, std = int(env["steps"]), float(env["dt"]), float(env["noise_std"])
    reward_kind = env.get("reward", "thesis")

    sprl_dds.configure_loopback()
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.topic import Topic
    from cyclonedds.sub import DataReader
    from cyclonedds.pub import DataWriter

    types = sprl_dds.load_types()
    dp = DomainParticipant(sprl_dds.domain_id())
    qos = sprl_dds.per_episode_qos()
    requests_topic = sprl_dds.dds_topic("episode_requests", args.namespace)
    requests = DataReader(
        dp,
        Topic(dp, requests_topic, types["EpisodeRequestBatch"], qos=qos),
        qos=qos,
    )
    results = DataWriter(
        dp,
        Topic(dp, sprl_dds.dds_topic("episode_results", args.namespace), types["EpisodeResultBatch"], qos=qos),
        qos=qos,
    )
    summaries = DataReader(
        dp,
        Topic(dp, sprl_dds.dds_topic("summary", args.namespace), types["IterationSummary"], qos=sprl_dds.latched_qos()),
        qos=sprl_dds.latched_qos(),
    )
    worker = f"{args.namespace.rstrip('/')}/{args.name}"
    print(f"{worker}: serving {requests_topic}", flush=True)
    served = 0
    deadline = time.monotonic() + args.max_seconds
    finished = False
    while time.monotonic() < deadline and not finished:
        for summary in sprl_dds.take_valid(summaries, 16):
            if summary.run_id == args.run_id and summary.iteration + 1 >= summary.iterations:
                finished = True
        batches = sprl_dds.take_valid(requests, 64)
        if not batches:
            time.sleep(0.0005)
            continue
        for req in batches:
            problem = batch_problem(req, args.run_id)
            if problem is not None:
                field, reason = problem
                print(
                    f"{requests_topic}: rejected EpisodeRequestBatch (iteration {req.iteration}): "
                    f"field `{field}` {reason}",
                    file=sys.stderr,
                )
                continue
            cd, td = req.context_dim, req.theta_dim
            rewards, successes = [], []
            for k, episode in enumerate(req.episodes):
                rng = np.random.Generator(np.random.PCG64([args.seed, req.iteration % 2**64, episode]))
                noise = std * rng.standard_normal((steps, 2)) if std > 0 else np.zeros((steps, 2))
                context = list(req.contexts[k * cd : (k + 1) * cd])
                theta = list(req.thetas[k * td : (k + 1) * td])
                reward, success = rollout(context, theta, noise, steps, dt, reward_kind)
                rewards.append(float(reward))
                successes.append(bool(success))
            if not rewards:
                continue
            results.write(
                types["EpisodeResultBatch"](
                    run_id=req.run_id,
                    iteration=req.iteration,
                    episodes=list(req.episodes),
                    rewards=rewards,
                    successes=successes,
                    worker=worker,
                )
            )
            served += len(rewards)
    print(f"{worker}: served {served} episodes", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

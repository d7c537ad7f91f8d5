"""A gate environment node in numpy (thesis 2.3 and 5.1) that serves the graph's episode
requests in place of the Rust environment node, over the PyPI `cyclonedds` package.

    python gate_env.py --params-file launch_scripts/params/gate-precision.yaml \
        --run-id RUN --seed 1 [--namespace /sprl] [--max-seconds 600]

Subscribes to <namespace>/episode_requests, publishes <namespace>/episode_results (and stops
when <namespace>/summary reports the run's last iteration), reading the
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
    requests = DataReader(
        dp,
        Topic(dp, sprl_dds.dds_topic("episode_requests", args.namespace), types["EpisodeRequest"], qos=qos),
        qos=qos,
    )
    results = DataWriter(
        dp,
        Topic(dp, sprl_dds.dds_topic("episode_results", args.namespace), types["EpisodeResult"], qos=qos),
        qos=qos,
    )
    summaries = DataReader(
        dp,
        Topic(dp, sprl_dds.dds_topic("summary", args.namespace), types["IterationSummary"], qos=sprl_dds.latched_qos()),
        qos=sprl_dds.latched_qos(),
    )
    worker = f"{args.namespace.rstrip('/')}/{args.name}"
    print(f"{worker}: serving {sprl_dds.dds_topic('episode_requests', args.namespace)}", flush=True)
    served = 0
    deadline = time.monotonic() + args.max_seconds
    finished = False
    while time.monotonic() < deadline and not finished:
        for summary in sprl_dds.take_valid(summaries, 16):
            if summary.run_id == args.run_id and summary.iteration + 1 >= summary.iterations:
                finished = True
        batch = sprl_dds.take_valid(requests, 256)
        if not batch:
            time.sleep(0.0005)
            continue
        for req in batch:
            if req.run_id != args.run_id:
                print(f"episode_requests: run_id {req.run_id!r} is not this run's", file=sys.stderr)
                continue
            if len(req.theta) < 14 or len(req.context) != 2:
                print(
                    f"episode_requests: iteration {req.iteration} episode {req.episode}: "
                    f"theta has {len(req.theta)} values, context {len(req.context)}",
                    file=sys.stderr,
                )
                continue
            rng = np.random.Generator(np.random.PCG64([args.seed, req.iteration % 2**64, req.episode]))
            noise = std * rng.standard_normal((steps, 2)) if std > 0 else np.zeros((steps, 2))
            reward, success = rollout(list(req.context), list(req.theta), noise, steps, dt, reward_kind)
            results.write(
                types["EpisodeResult"](
                    run_id=req.run_id,
                    iteration=req.iteration,
                    episode=req.episode,
                    reward=float(reward),
                    success=bool(success),
                    worker=worker,
                )
            )
            served += 1
    print(f"{worker}: served {served} episodes", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

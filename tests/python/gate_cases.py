"""Random noise-free gate episodes and the rewards `envs/python/gate.py` gives them, for
tests/ros2_environment.rs to recompute with the Rust gate (envs/src/gate/).

    python gate_cases.py --out cases.json [--n 6000] [--seed 7]

Writes {"configs": {name: environment parameters}, "cases": [{config, context, theta, reward,
success}]}, every float as the integer of its IEEE bits: contexts uniform in the gate's bounds; thetas half near a working two-stage
controller (crashes close to the gate and passes), half uniform in the authors' bounds +-10
(crashes anywhere, diverging controllers); both rewards (thesis, authors).
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "envs" / "python"))
import gate  # noqa: E402

CONFIGS = {
    "thesis": {"env": "gate", "reward": "thesis", "noise_std": 0.0, "steps": 100, "dt": 0.05},
    "authors": {"env": "gate", "reward": "authors", "noise_std": 0.0, "steps": 100, "dt": 0.05, "theta_dim": 16},
}
# The working two-stage controller of envs/tests/gate.rs (fn two_stage).
TWO_STAGE = [2.0, 0.0, 0.0, 2.0, -5.0, 1.0, 0.0, 5.0, 0.0, 0.0, 5.0, -5.0, 1.0, 0.0]


def bits(values: list[float]) -> list[int]:
    """The IEEE bits of each double (a JSON number parser need not round decimals correctly)."""
    return [struct.unpack("<Q", struct.pack("<d", v))[0] for v in values]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--n", type=int, default=6000)
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()
    r = np.random.default_rng(args.seed)
    gates = {name: gate.Gate(c) for name, c in CONFIGS.items()}
    cases = []
    for i in range(args.n):
        name = "thesis" if i % 3 else "authors"
        context = [float(r.uniform(-5.0, 5.0)), float(r.uniform(0.1, 0.5))]
        if i % 2 == 0:
            theta = [v + float(r.uniform(-0.5, 0.5)) for v in TWO_STAGE]
            theta[6] = context[0] + float(r.uniform(-1.0, 1.0))
        else:
            theta = [float(r.uniform(-10.0, 10.0)) for _ in range(14)]
        if name == "authors":
            theta += [float(r.uniform(-10.0, 10.0)) for _ in range(2)]
        reward, success = gates[name].rollout(context, theta, None)
        cases.append(
            {
                "config": name,
                "context": bits(context),
                "theta": bits(theta),
                "reward": bits([reward])[0],
                "success": success,
            }
        )
    with open(args.out, "w") as f:
        json.dump({"configs": CONFIGS, "cases": cases}, f)
    print(f"gate_cases: {len(cases)} cases written to {args.out}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

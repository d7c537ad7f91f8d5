"""Follows a running sprl graph as a ROS 2 tool would, over the PyPI `cyclonedds` package, and
checks what it sees: every episode result (each episode of every EpisodeResultBatch) and every
iteration summary.

    python subscriber.py --run-id RUN --episodes 100 --iterations 5 [--namespace /sprl] \
        [--timeout 300] [--settle 10] [--linger 0] [--report report.json]

Checks, failing (exit 1) on the first violation:
- result batches: the run id is the run's, `rewards` and `successes` hold one value per episode,
  the episodes are ascending, each episode index is below --episodes, each reward is finite;
- summaries: the run id, iterations ascending, every float finite, rates in [0, 1], the run's
  iteration count as given;
- for every summarised iteration whose results it saw from the start (all but the first it
  heard of), all --episodes results arrive (within --settle seconds of the summary: the two
  topics are not ordered against each other), and the summary's mean reward and success rate
  are those of the distinct results (duplicates, from re-requests, are counted once).
Exits 0 once the summary of the last iteration arrived and everything held (after --linger
seconds more with its participant still up, so that it leaves after a graph that lingers less);
writes a JSON report.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import sprl_dds


class Failure(Exception):
    pass


def check(condition: bool, message: str) -> None:
    if not condition:
        raise Failure(message)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run-id", required=True)
    parser.add_argument("--episodes", type=int, required=True)
    parser.add_argument("--iterations", type=int, required=True)
    parser.add_argument("--namespace", default="/sprl")
    parser.add_argument("--timeout", type=float, default=300.0)
    parser.add_argument("--settle", type=float, default=10.0, help="seconds a summary waits for its results")
    parser.add_argument("--linger", type=float, default=0.0)
    parser.add_argument("--report")
    args = parser.parse_args()

    sprl_dds.configure_loopback()
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    types = sprl_dds.load_types()
    dp = DomainParticipant(sprl_dds.domain_id())
    episode_qos = sprl_dds.per_episode_qos()
    results = DataReader(
        dp,
        Topic(dp, sprl_dds.dds_topic("episode_results", args.namespace), types["EpisodeResultBatch"], qos=episode_qos),
        qos=episode_qos,
    )
    # Transient-local like the writer, with a deep reader history so that no summary is
    # replaced before it is taken.
    summary_qos = Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(1000),
    )
    summaries = DataReader(
        dp,
        Topic(dp, sprl_dds.dds_topic("summary", args.namespace), types["IterationSummary"], qos=sprl_dds.latched_qos()),
        qos=summary_qos,
    )
    print("subscriber: following", args.namespace, flush=True)
    started = time.monotonic()
    # When the results reader first matched a writer, and when the first result came (seconds
    # after "following"): a sample that a writer sends before this reader matched it is lost.
    matched_at = None
    first_result_at = None

    seen: dict[tuple[int, int], tuple[float, bool]] = {}
    duplicates = 0
    # EpisodeResultBatch samples taken (each environment node publishes one or more per request
    # batch it served).
    batches = 0
    first_result_iteration = None
    checked = []
    # Summaries whose results are not all in yet, with the time they arrived.
    pending = []
    last_summary = -1
    deadline = time.monotonic() + args.timeout
    report = {"run_id": args.run_id, "ok": False}
    try:
        done = False
        # The last iteration's summary arrived (done once its check is too).
        last_arrived = False
        while not done:
            check(time.monotonic() < deadline, f"timeout after {args.timeout} s at summary {last_summary}")
            got = False
            if matched_at is None and results.get_subscription_matched_status().current_count > 0:
                matched_at = time.monotonic() - started
            for b in sprl_dds.take_valid(results, 512):
                got = True
                batches += 1
                if first_result_at is None:
                    first_result_at = time.monotonic() - started
                where = f"episode_results: batch of iteration {b.iteration}"
                check(b.run_id == args.run_id, f"{where}: field `run_id` is {b.run_id!r}")
                n = len(b.episodes)
                for field in ("rewards", "successes"):
                    got_n = len(getattr(b, field))
                    check(got_n == n, f"{where}: field `{field}` has {got_n} values, expected {n}")
                for k, episode in enumerate(b.episodes):
                    if k > 0:
                        check(
                            episode > b.episodes[k - 1],
                            f"{where}: field `episodes[{k}]` is {episode} after {b.episodes[k - 1]}, not ascending",
                        )
                    check(0 <= episode < args.episodes, f"{where}: field `episodes[{k}]` is {episode}")
                    reward, success = b.rewards[k], bool(b.successes[k])
                    check(
                        math.isfinite(reward),
                        f"{where}: field `rewards[{k}]` is {reward} (episode {episode})",
                    )
                    key = (b.iteration, episode)
                    if key in seen:
                        duplicates += 1
                        check(seen[key] == (reward, success), f"episode_results: duplicate {key} differs")
                        continue
                    seen[key] = (reward, success)
                    if first_result_iteration is None:
                        first_result_iteration = b.iteration
            for s in sprl_dds.take_valid(summaries, 64):
                got = True
                check(s.run_id == args.run_id, f"summary: run_id {s.run_id!r}")
                check(s.iteration > last_summary, f"summary: iteration {s.iteration} after {last_summary}")
                check(s.iterations == args.iterations, f"summary: iterations {s.iterations}")
                for field in (
                    "epsilon", "alpha", "eta_p", "eta_mu", "mean_reward", "success_rate", "eval_reward",
                    "eval_success", "greedy_success", "kl_to_target", "context_entropy",
                ):
                    check(math.isfinite(getattr(s, field)), f"summary {s.iteration}: {field} not finite")
                for field in ("success_rate", "eval_success", "greedy_success"):
                    check(0.0 <= getattr(s, field) <= 1.0, f"summary {s.iteration}: {field} out of [0, 1]")
                last_summary = s.iteration
                if first_result_iteration is not None and s.iteration > first_result_iteration:
                    # Results of iteration i are all published before its summary, but on
                    # another topic: DDS orders samples per writer only, so the check waits
                    # until the iteration's results are in (at most --settle seconds).
                    pending.append((s, time.monotonic()))
                if s.iteration + 1 >= args.iterations:
                    last_arrived = True
            still = []
            for s, since in pending:
                rewards = [seen[(s.iteration, e)] for e in range(args.episodes) if (s.iteration, e) in seen]
                if len(rewards) < args.episodes:
                    check(
                        time.monotonic() - since < args.settle,
                        f"summary {s.iteration}: saw {len(rewards)} of {args.episodes} results "
                        f"{args.settle} s after the summary",
                    )
                    still.append((s, since))
                    continue
                mean = math.fsum(r for r, _ in rewards) / args.episodes
                rate = sum(1 for _, ok in rewards if ok) / args.episodes
                check(
                    abs(mean - s.mean_reward) <= 1e-9 * max(1.0, abs(mean)),
                    f"summary {s.iteration}: mean_reward {s.mean_reward} but results give {mean}",
                )
                check(abs(rate - s.success_rate) <= 1e-12, f"summary {s.iteration}: success_rate {s.success_rate} vs {rate}")
                checked.append(s.iteration)
            pending = still
            done = last_arrived and not pending
            if not got:
                time.sleep(0.001)
        check(len(checked) >= 1, "no iteration could be checked against its results")
        report.update(ok=True)
    except Failure as failure:
        report["failure"] = str(failure)
        print("subscriber: FAIL:", failure, file=sys.stderr, flush=True)
    report.update(
        results=len(seen),
        duplicates=duplicates,
        result_batches=batches,
        last_summary=last_summary,
        checked_iterations=checked,
        # The results not seen of every iteration up to the last summary, as
        # [iteration, episode] pairs (at most 20 listed).
        missing=[
            [i, e]
            for i in range(min([0] + [k[0] for k in seen]), last_summary + 1)
            for e in range(args.episodes)
            if (i, e) not in seen
        ][:20],
        results_matched_at=matched_at,
        first_result_at=first_result_at,
        # Cyclone's own counts for the results reader.
        sample_lost=results.get_sample_lost_status().total_count,
        sample_rejected=results.get_sample_rejected_status().total_count,
    )
    if args.report:
        with open(args.report, "w") as f:
            json.dump(report, f, indent=1)
    print("subscriber:", json.dumps(report), flush=True)
    time.sleep(args.linger)
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())

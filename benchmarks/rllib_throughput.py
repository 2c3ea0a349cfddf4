"""Training throughput: RLlib on one and on two Ray nodes against SB3, the same PPO.

Run in the RLlib venv (``.venv-rllib/bin/python benchmarks/rllib_throughput.py``; in a
venv without Ray it says so and exits). All three train ``balance_mappo``'s settings
(MAPPO, 8 drones, 4 envs, 128 env steps per env and update, 5 epochs) for the same
number of updates through ``rcdpr-train``'s own engines, one after the other in this run:

- SB3: the batched vector env in this process;
- RLlib, one node: a local Ray with 2 CPUs, 2 env runners (2 envs each);
- RLlib, two nodes: a loopback cluster of two 1-CPU nodes, one env runner on each.

Env steps per second are read off each run's ``tb/progress.csv`` between its first and
last update (start-up excluded), with the seconds per update.
"""

from __future__ import annotations

import csv
import os
import sys
import tempfile
from pathlib import Path

UPDATES = 8
DRONES = 8
ENV_STEPS_PER_UPDATE = 4 * 128


def _rate(run_dir: Path) -> tuple[float, float]:
    """``(env steps per second, seconds per update)`` between the first and last rows."""
    with open(run_dir / "tb" / "progress.csv") as fh:
        rows = [r for r in csv.DictReader(fh) if r.get("time/total_timesteps")]
    first, last = rows[0], rows[-1]
    slots = float(last["time/total_timesteps"]) - float(first["time/total_timesteps"])
    seconds = float(last["time/time_elapsed"]) - float(first["time/time_elapsed"])
    updates = len(rows) - 1
    return slots / DRONES / seconds, seconds / updates


def main() -> None:
    # Ray reads this at import: without it, a driver replaces the loopback cluster's
    # 127.0.0.1 by the machine's own address (and finds nothing listening there).
    os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    try:
        import ray
        from ray.cluster_utils import Cluster
    except ImportError:
        print("needs Ray RLlib: run it with .venv-rllib/bin/python (make install-rllib)")
        return
    from rcdpr_train.config import load_train_config
    from rcdpr_train.engines import ppo, rllib

    total = UPDATES * ENV_STEPS_PER_UPDATE * DRONES
    common = [f"total_timesteps={total}", "eval_episodes=0", f"checkpoint_every={total}"]
    results: dict[str, tuple[float, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        cfg = load_train_config("balance_mappo", common)
        ppo.train(cfg, Path(tmp) / "sb3", progress_bar=False)
        results["SB3 PPO (batched env, 1 process)"] = _rate(Path(tmp) / "sb3")

        cfg = load_train_config("balance_rllib", common)
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        rllib.train(cfg, Path(tmp) / "one")
        ray.shutdown()
        results["RLlib, 1 node (2 env runners)"] = _rate(Path(tmp) / "one")

        head = {"num_cpus": 1, "node_ip_address": "127.0.0.1", "include_dashboard": False}
        cluster = Cluster(initialize_head=True, head_node_args=head)
        cluster.add_node(num_cpus=1, node_ip_address="127.0.0.1")
        cluster.wait_for_nodes()
        try:
            rllib.train(cfg, Path(tmp) / "two", address=cluster.address)
        finally:
            ray.shutdown()
            cluster.shutdown()
        results["RLlib, 2 nodes (1 env runner each)"] = _rate(Path(tmp) / "two")

    print(f"\n{UPDATES} updates of {ENV_STEPS_PER_UPDATE} env steps ({DRONES} drones), balance")
    print(f"{'engine':40s} {'env steps/s':>12s} {'s / update':>11s}")
    sb3 = results["SB3 PPO (batched env, 1 process)"][0]
    for name, (rate, per_update) in results.items():
        print(f"{name:40s} {rate:12.0f} {per_update:11.2f}   ({rate / sb3:.2f}x SB3)")
    sys.stdout.flush()


if __name__ == "__main__":
    main()

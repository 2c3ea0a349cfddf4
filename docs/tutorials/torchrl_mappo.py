"""Use the env from TorchRL: MAPPO with TorchRL's own modules, collector and loss.

TorchRL's ``PettingZooWrapper`` takes the PettingZoo Parallel env as it is
(``return_state=True`` adds the global state; the actions are continuous). The drones
form one group; the actor is one MLP shared by them, each reading its own observation,
and the critic a centralised MLP that reads every drone's observation (MAPPO). The
reward terms arrive as tensors under ``("next", group, "info")``::

    .venv/bin/python docs/tutorials/torchrl_mappo.py --iterations 20
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data.replay_buffers import ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.data.replay_buffers.storages import LazyTensorStorage
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import check_env_specs
from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal
from torchrl.objectives import ClipPPOLoss, ValueEstimators

import rcdpr_env


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="balance")
    parser.add_argument("--drones", type=int, default=4)
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--frames", type=int, default=400, help="env steps per iteration")
    parser.add_argument("--episode-steps", type=int, default=200)
    args = parser.parse_args(argv)
    torch.manual_seed(0)

    env = PettingZooWrapper(
        rcdpr_env.parallel_env(
            task=args.task, num_drones=args.drones, max_episode_steps=args.episode_steps
        ),
        return_state=True,
        categorical_actions=False,
        seed=0,
    )
    check_env_specs(env)
    group = next(iter(env.group_map))  # "drone": every drone in one group
    obs_dim = env.observation_spec[group, "observation"].shape[-1]
    action_spec = env.full_action_spec_unbatched[group, "action"]
    act_dim = action_spec.shape[-1]

    actor = ProbabilisticActor(
        TensorDictModule(
            nn.Sequential(
                MultiAgentMLP(obs_dim, 2 * act_dim, n_agents=args.drones, centralised=False,
                              share_params=True, depth=2, num_cells=64,
                              activation_class=nn.Tanh),
                NormalParamExtractor(),
            ),
            in_keys=[(group, "observation")],
            out_keys=[(group, "loc"), (group, "scale")],
        ),
        spec=action_spec,
        in_keys=[(group, "loc"), (group, "scale")],
        out_keys=[(group, "action")],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        return_log_prob=True,
    )  # fmt: skip
    critic = TensorDictModule(
        MultiAgentMLP(obs_dim, 1, n_agents=args.drones, centralised=True, share_params=True,
                      depth=2, num_cells=64, activation_class=nn.Tanh),
        in_keys=[(group, "observation")],
        out_keys=[(group, "state_value")],
    )  # fmt: skip

    collector = Collector(
        env,
        actor,
        frames_per_batch=args.frames,
        total_frames=args.frames * args.iterations,
        device="cpu",
        auto_register_policy_transforms=False,  # the policy needs no extra transforms
    )
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(args.frames),
        sampler=SamplerWithoutReplacement(),
        batch_size=min(args.frames, 200),
    )
    loss = ClipPPOLoss(actor_network=actor, critic_network=critic, clip_epsilon=0.2)
    loss.set_keys(
        reward=(group, "reward"),
        action=(group, "action"),
        value=(group, "state_value"),
        done=(group, "done"),
        terminated=(group, "terminated"),
    )
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
    optimiser = torch.optim.Adam(loss.parameters(), lr=3e-4)

    for iteration, batch in enumerate(collector):
        with torch.no_grad():
            loss.value_estimator(
                batch,
                params=loss.critic_network_params,
                target_params=loss.target_critic_network_params,
            )
        buffer.extend(batch.reshape(-1))
        for _ in range(args.frames // buffer.batch_size):
            terms = loss(buffer.sample())
            total = terms["loss_objective"] + terms["loss_critic"] + terms["loss_entropy"]
            optimiser.zero_grad()
            total.backward()
            nn.utils.clip_grad_norm_(loss.parameters(), 0.5)
            optimiser.step()
        reward = batch["next", group, "reward"].mean().item()
        print(f"iteration {iteration}: mean drone reward per step {reward:.3f}")
    collector.shutdown()
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

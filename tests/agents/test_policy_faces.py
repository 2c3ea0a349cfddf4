"""One policy drives the Gymnasium and the PettingZoo faces through the helpers."""

from __future__ import annotations

import numpy as np

from rcdpr_agents import (
    ZeroWorld,
    gym_action,
    observations_from_gym,
    observations_from_parallel,
    parallel_actions,
    run_episode,
)
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.gym_env import CableTransportEnv
from rcdpr_env.envs.parallel_env import CableTransportParallelEnv

STEPS = 15


def test_a_baseline_drives_both_faces_like_the_core() -> None:
    """Same seed: the same commanded tensions from the Gymnasium face, the PettingZoo face
    and ``run_episode`` on a bare core (float32 actions on the faces, hence 1e-4 N)."""
    policy = ZeroWorld()  # payload frame on balance: non-zero actions that read the core
    genv = CableTransportEnv("balance")
    obs, _ = genv.reset(seed=7)
    policy.reset(genv.core, 7)
    gym_tensions = []
    for _ in range(STEPS):
        a = policy.act(observations_from_gym(obs, genv.num_agents), genv.core)
        obs, _, terminated, _, info = genv.step(gym_action(a))
        gym_tensions.append(info["tension_cmd"])
        assert not terminated
    penv = CableTransportParallelEnv("balance")
    pobs, _ = penv.reset(seed=7)
    agents = list(penv.possible_agents)
    policy.reset(penv.core, 7)
    par_tensions = []
    for _ in range(STEPS):
        a = policy.act(observations_from_parallel(pobs, agents), penv.core)
        pobs, _, _, _, infos = penv.step(parallel_actions(a, agents))
        par_tensions.append(infos[agents[0]]["tension_cmd"])
    np.testing.assert_array_equal(np.array(gym_tensions), np.array(par_tensions))
    core_run = run_episode(TransportCore("balance"), ZeroWorld(), 7, max_steps=STEPS, record=True)
    np.testing.assert_allclose(core_run.tension_cmd, np.array(gym_tensions), atol=1e-4)

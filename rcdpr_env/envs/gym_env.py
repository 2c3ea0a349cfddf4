"""Gymnasium face of the cable transport environment (one policy acts for the whole team)."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from numpy.typing import NDArray

from rcdpr_env.envs.card import fill_card
from rcdpr_env.envs.core import TransportCore
from rcdpr_env.envs.spaces import (
    ACTION_DIM,
    RENDER_MODES,
    CoreFace,
    check_render_mode,
    check_seed,
    real_actions,
    team_spaces,
)


class CableTransportEnv(CoreFace, gymnasium.Env[NDArray[np.float32], NDArray[np.float32]]):
    r"""## Description

    A team of ``m`` quadrotors (8 by default) carries a rigid box payload on ``m``
    cables: the team is a reconfigurable cable-driven parallel robot (C. Masone,
    H. H. Bülthoff, P. Stegagno, "Cooperative Transportation of a Payload using
    Quadrotors: a Reconfigurable Cable-Driven Parallel Robot", IROS 2016). Inside every
    env step the paper's dual-space controller runs in closed loop on a MuJoCo
    simulation (slack-capable cables): it makes the payload track its reference pose,
    distributes the required wrench among the cables (tensions bounded in
    ``[t_min, t_max]``) and flies each drone to its cable anchor. What the controller
    leaves free is the *internal motion* of the team, the rotation of each cable about
    its attachment point, which does not disturb the payload: that is what the agent
    chooses, one 2-D rate per cable.

    One env step is ``control_ticks_per_step`` control ticks (5 × 10 ms = 0.05 s,
    20 Hz). The tasks (registered in :mod:`rcdpr_env.envs.scenes`, settings in
    ``configs/tasks/*.yaml``):

    {task_list}

    This class is a thin face over :class:`rcdpr_env.envs.core.TransportCore`; the
    PettingZoo face :class:`rcdpr_env.envs.parallel_env.CableTransportParallelEnv`
    runs exactly the same logic with one agent per drone.

    ```python
    import gymnasium
    import rcdpr_env  # registers rcdpr_env/CableTransport-v0

    env = gymnasium.make("rcdpr_env/CableTransport-v0", task="gap", num_drones=8)
    obs, info = env.reset(seed=0)
    ```

    ## Action Space

    ``Box(-1, 1, (2m,), float32)``. The flat action is reshaped row-major to
    ``(m, 2)``: drone ``i`` owns entries ``2i`` and ``2i + 1``, ``(a_i0, a_i1)``.
    Values outside ``[-1, 1]`` are clipped; NaN / inf or a wrong shape raise
    ``ValueError`` (naming the drone, ``drone_i``, for a non-finite entry).

    | Num      | Action                                                    | Min | Max |
    |----------|-----------------------------------------------------------|-----|-----|
    | 2i       | drone i: azimuth rate of its cable (along ``u_i``)        | -1  | 1   |
    | 2i + 1   | drone i: elevation rate of its cable (along ``v_i``)      | -1  | 1   |

    For cable ``i`` with reference direction ``n_i`` (from the payload attachment point
    to the drone) expressed in the *action frame*, ``(u_i, v_i)`` is the tangent basis
    of the sphere at ``n_i``: ``u_i = normalize(e3 × n_i)`` turns the cable
    counter-clockwise about the frame's z axis (azimuth) and ``v_i = u_i × n_i`` tilts
    it away from that axis (elevation); within 1e-6 of the axis ``u_i`` falls back to
    the frame's y axis projected on the tangent plane. The target cable angular
    velocity is ``ω_i = max_rate · n_i × (a_i0 u_i + a_i1 v_i)`` (``max_rate`` =
    0.5 rad/s by default), smoothed by a critically damped 2nd-order filter (time
    constant ``action_time_constant``) so that the controller's feed-forward stays exact.

    * ``action_frame: payload`` (``balance``, ``formation``): ω is relative to the
      payload *reference* frame, ``ω_n = ω_d + R_d ω``. The zero action keeps every
      cable fixed in the payload frame: the paper's eq. (29), the controller alone.
    * ``action_frame: world`` (``gap``): ``ω_n = ω``; the zero action holds the cables
      still in the world frame.

    **Action interface** (``action_mode``). ``rate`` (the default, above): the action
    is the cable's rotation rate. ``offset``: the action is the cable's target
    deviation from its rest direction in the action frame, ``max_offset · a_i1`` rad
    of polar angle away from the frame's z axis and ``max_offset · a_i0`` rad of
    azimuth arc, and the env commands the internal-motion rate
    ``ω_i = offset_gain · n_i × n_i*`` towards it (its norm capped at ``max_rate``,
    then the same filter). Each drone still moves its cable only through a rotation
    rate in K(N), and the zero action is still eq. (29) from the rest formation of
    every reset; but a constant bias in a policy's output now gives a bounded
    deviation instead of a drift that grows without bound, which is what makes the
    task learnable from scratch (``docs/learning.md``). The baselines act through the
    rate interface; evaluations compare them with offset-mode policies on the same
    task (``rcdpr_env.envs.tasks.ACTION_INTERFACE_KEYS``). ``polar_rate`` mixes the
    two: ``a_i1`` is the rate of the cable's polar angle, ``max_rate · a_i1`` rad/s (the
    rate mode's v channel), and ``a_i0`` its target azimuth offset, ``max_offset · a_i0``
    of arc from rest, steered at ``offset_gain`` (the speed capped at ``max_rate``). A
    policy can then hold a formation radius by feedback, with no steady-state error,
    without an azimuth bias drifting drones into each other; the zero action is still
    eq. (29) from the rest formation of every reset.

    ## Observation Space

    ``Box(-10, 10, (m · obs_dim,), float32)``: the concatenation of the per-agent
    observation rows, drone 0 first (``obs_dim = 30 + 3k`` with ``k = neighbours``,
    2 by default: 36). Row ``i`` (every entry clipped to ``[-10, 10]``). The entries
    are scaled to O(1) by design; sub-millimetre ones (tracking errors) stay small, so
    running-statistics normalisation (SB3's ``VecNormalize``) would blow their noise up
    and is off in the shipped training configs:

    {observation_table}

    Goal entries: ``balance`` and ``formation``: ``(target radius, radius − target,
    0)`` in m (``formation`` with ``goal.fine_error_scale: s``: the third entry is
    ``(radius − target) / s``, a fine view of the radius error); ``gap``:
    ``(window_x − p_x, window half width, team half extent)`` in m, the half extent
    being the largest lateral drone distance from the window's centre line plus the
    drone radius (the team fits when it is below the half width).
    With ``observation_noise_std > 0`` Gaussian noise is added to the scaled entries.
    ``env.unwrapped.observation_structure`` names the parts of a row with their sizes, in
    order (as Gymnasium v5's MuJoCo envs do; the PettingZoo face has the same property).

    ## Rewards

    A weighted sum of named terms (Gymnasium MuJoCo v5 style). ``info["reward_<term>"]``
    is every *weighted* term (0.0 for terms the task leaves out); they sum to the
    reward (:func:`rcdpr_env.envs.rewards.terms_from_info` collects them). Weights are
    in ``reward_weights`` (``configs/tasks/*.yaml``).

    {reward_table}

    Every task's per-step reward is positive for eq. (29) (``formation``: alive 3.0
    against its radius error of about 0.2 m; with alive 1.0 the per-step reward was
    negative, and ending the episode early paid more than any behaviour a learner finds
    first), and ``termination`` (weight 50 on ``formation`` and ``gap``) prices an early
    end. ``info["agent_rewards"]`` (m,) is each drone's reward: the team
    reward by default; with ``agent_reward: local`` drone i's own share
    (:func:`rcdpr_env.envs.rewards.agent_rewards`: its summand of the per-cable means,
    half its pair penalties, the shared terms), whose mean is the team reward.

    The formation error is the radius error (``balance``, ``formation``) or, for
    ``gap``, the mean over drones of each drone's excess lateral reach over the window's
    half width while the payload is within the resting radius + 1 m of the window.

    ## Starting State

    The MuJoCo ``hover`` keyframe: the payload at rest at ``initial_position``
    (``[0, 0, 1]`` m; ``gap``: ``[-1.6, 0, 1]``) with identity attitude, the cables
    along their resting directions (ring layout, 60° from vertical), each drone tilted
    to hold its hover tension. What is random (drawn from the seeded ``np_random``):
    the ``balance`` / ``formation`` reference trajectory (amplitudes 30–100 % of the
    configured maxima, periods, phases), the ``formation`` radius schedule, the
    physics perturbations of ``randomize`` and the wind and observation noise, when
    enabled. ``gap`` draws its window and path uniformly from the ``[low, high]`` ranges
    of ``configs/tasks/gap.yaml`` (a number there is a fixed value). The same seed gives
    the same trajectory bit for bit.

    ## Episode End

    ``terminated`` is True when one of these happens; ``info["termination_code"]`` is
    its row below (1–7; 0 otherwise) and
    :func:`rcdpr_env.envs.terminations.termination_reason` names it (``""`` for 0):

    {termination_table}

    The first three are checked at every control tick (the step then ends early), the
    others at the end of the step. ``truncated`` is True when the ``TimeLimit`` wrapper
    of the registration reaches ``max_episode_steps = 400`` (20 s); the env itself
    always returns ``truncated=False``.

    ## Info

    The same keys at reset and at every step, each a number, a bool or a fixed-shape
    float array (what ``torch.as_tensor`` takes, so that tensor-based clients such as
    TorchRL can stack it):
    ``tension_cmd`` (m,), ``tension_meas`` (m,), ``tension_no_td`` (m,) (the λ = 0
    solution), ``tension_max`` (m,) (each cable's upper bound now: lower on
    ``drone_fault`` after the fault), ``td_feasible`` (bool), ``cable_dirs`` (m, 3)
    (measured, world),
    ``payload_pos_err`` (m), ``payload_rot_err`` (rad), ``formation_err`` (m),
    ``formation_radius`` (m), ``reward_<term>`` (one float per term above, 0.0 at
    reset), ``agent_rewards`` (m,), ``termination_code`` (int, 0 while
    running), ``time`` (s). The arrays are fresh every step.

    ## Arguments

    ```python
    gymnasium.make("rcdpr_env/CableTransport-v0", task="balance", render_mode=None, **overrides)
    ```

    * ``task``: a registered task (the list above; ``"balance"`` when None).
    * ``render_mode``: ``None``, ``"rgb_array"`` (640 × 480 frames from the tracking
      camera, cables coloured by tension; headless with ``MUJOCO_GL=egl``) or
      ``"human"`` (MuJoCo's passive viewer, synced at every step).
    * ``overrides``: any field of :class:`rcdpr_env.envs.tasks.TaskConfig`, merged into
      the task's YAML defaults (nested mappings merge key by key). Unknown keys or bad
      values raise :class:`rcdpr_env.validation.ConfigError` naming the field.

    | override              | default  | meaning                                                  |
    |-----------------------|----------|----------------------------------------------------------|
    | system                | default  | system config name (``configs/systems/NAME.yaml``)       |
    | system_overrides      | per task | dotted ``key=value`` overrides of the system config,     |
    |                       |          | applied after the task's own (``gap`` sets its start)    |
    | num_drones            | None     | team size m in 3..16 (None: the system's, 8); below 6    |
    |                       |          | the payload task drops to ``[x, y, z]``                  |
    | control_ticks_per_step| 5        | control ticks (10 ms) per env step (1..100)              |
    | max_rate              | 0.5      | rad/s of cable rotation at \|action\| = 1                |
    | action_frame          | payload  | ``payload`` or ``world`` (``gap``: world)                |
    | action_time_constant  | 0.15     | s, smoothing of the commanded rates                      |
    | action_mode           | rate     | ``rate``, ``offset`` or ``polar_rate`` (see above)       |
    | max_offset            | 0.5      | rad, offset deviation at \|action\| = 1 (0..1]           |
    | offset_gain           | 2.0      | 1/s, rate per rad of angle to the offset target          |
    | agent_reward          | team     | ``team`` or ``local`` (``info["agent_rewards"]``)        |
    | neighbours            | 2        | k nearest drones observed (0..15, ≤ m − 1)               |
    | reference             | per task | payload reference spec (amplitudes, periods, speed, ...) |
    | goal                  | per task | formation radius schedule or window geometry             |
    | reward_weights        | per task | weight of each reward term (unknown terms rejected)      |
    | termination           | see above| ``slack_tension``, ``slack_time``, ``infeasible_time``,  |
    |                       |          | ``max_position_error``, ``max_rotation_error``,          |
    |                       |          | ``min_drone_distance``                                   |
    | randomize             | {}       | relative spreads of ``payload_mass``, ``payload_inertia``,|
    |                       |          | ``cable_length``; ``payload_com`` in m (physics only)    |
    | wind_force_std        | 0.0      | N, Ornstein-Uhlenbeck gusts on drones and payload        |
    | wind_time_constant    | 1.0      | s                                                        |
    | observation_noise_std | 0.0      | std of Gaussian noise on the scaled observations         |
    | action_delay_steps    | 0        | env steps between an action and its effect (0..400)      |

    The MuJoCo handles are ``env.unwrapped.model`` and ``env.unwrapped.data``; the
    shared core is ``env.unwrapped.core``.

    ## Vectorized environments

    ``gymnasium.make_vec("rcdpr_env/CableTransport-v0", num_envs=K, **overrides)`` builds
    the batched :class:`rcdpr_env.envs.vector_env.CableTransportVectorEnv` (the
    ``vector_entry_point``): the K teams' controllers run as one compiled call per control
    tick and their physics on worker threads (``num_threads``), with Gymnasium's
    autoreset modes (``autoreset_mode``). Env k equals this env reset with seed
    ``seed + k``, bit for bit. ``vectorization_mode="sync"`` / ``"async"`` give Gymnasium's
    own vector envs over this class.

    ## Version History

    * v0: initial version. Since 0.1.0 the info is flat and tensor-friendly
      (``reward_<term>`` floats and an integer ``termination_code`` replace the
      ``reward_terms`` dict and the ``termination_reason`` string); observations, rewards
      and dynamics are unchanged, so results stay comparable.
    """

    # Class default for gymnasium.make; each instance sets its own render_fps (as in
    # Gymnasium's MuJoCo envs), so this is an overridable attribute, not a ClassVar.
    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 20}  # noqa: RUF012

    def __init__(
        self, task: str | None = None, render_mode: str | None = None, **overrides: Any
    ) -> None:
        check_render_mode(render_mode)
        self.core = TransportCore(task, render_mode, **overrides)
        self.render_mode = render_mode
        self.num_agents = self.core.num_agents
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.core.step_dt)}
        # Box's type parameter admits integer dtypes too; these boxes are float32.
        action_space, observation_space = team_spaces(self.num_agents, self.core.obs_dim)
        self.action_space = action_space  # type: ignore[assignment]
        self.observation_space = observation_space  # type: ignore[assignment]

    @property
    def dt(self) -> float:
        """Duration of one env step (s)."""
        return self.core.step_dt

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode; everything random is drawn from ``self.np_random``."""
        super().reset(seed=check_seed(seed))
        obs, info = self.core.reset(self.np_random)
        if self.render_mode == "human":
            self.core.render()
        return obs.reshape(-1).copy(), info

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Advance one env step (``control_ticks_per_step`` control ticks)."""
        a = real_actions(action, "action")
        expected = self.action_space.shape
        if a.shape != expected:
            raise ValueError(
                f"action must have shape {expected} (2 entries per drone, drone_i at 2i, 2i+1), "
                f"got {a.shape}"
            )
        out = self.core.step(a.reshape(self.num_agents, ACTION_DIM))
        if self.render_mode == "human":
            self.core.render()
        return out.observations.reshape(-1).copy(), out.reward, out.terminated, False, out.info


if CableTransportEnv.__doc__:  # None under python -OO
    CableTransportEnv.__doc__ = fill_card(CableTransportEnv.__doc__)

"""Factories of the parts every learner builds from: the environment, the seed-batched
Q-networks and the greedy actor over them."""

from __future__ import annotations

from torchrl.data import Categorical
from torchrl.modules import QValueActor

from uavswarm.rl.config import TrainConfig
from uavswarm.rl.nets import EgocentricView, SeedBatchedMLP, SwarmQNetwork
from uavswarm.task.env import CoverageEnv

N_ACTIONS = 4


def make_env(
    cfg: TrainConfig, options: dict, per_uav_steps: bool, envs_per_seed: int = 1, max_cycles: int | None = None
) -> CoverageEnv:
    """The run's map and swarm with the learner's reward constants and observation ``options``.

    ``envs_per_seed`` replicas per seed (rows ``s * envs_per_seed + e``); ``max_cycles`` replaces
    the run's flight budget (the DQN's shorter training episodes)."""
    rewards = cfg.model.rewards
    return CoverageEnv(
        cfg.layout.grid,
        cfg.n_uavs,
        (len(cfg.seeds) * envs_per_seed,),
        starts=cfg.layout.starts,
        max_cycles=max_cycles or cfg.max_cycles,
        per_uav_steps=per_uav_steps,
        new_cell_reward=rewards.new_cell,
        revisit_reward=rewards.revisit,
        invalid_reward=rewards.invalid,
        device=cfg.device,
        **options,
    )


def make_qnet(
    cfg: TrainConfig, env: CoverageEnv, output: str, egocentric: bool = False, identity: bool = False
) -> SwarmQNetwork:
    """One network per UAV (local) or one shared (global), each with weights per seed.

    ``egocentric`` looks through :class:`EgocentricView`; ``identity`` appends the UAV's one-hot
    index to the input."""
    view = EgocentricView(env.height, env.width) if egocentric else None
    in_features = view.out_features(env.n_planes) if view is not None else env.n_planes * env.n_cells
    sizes = [in_features + (cfg.n_uavs if identity else 0), *cfg.model.hidden, N_ACTIONS]
    mlp = SeedBatchedMLP(cfg.seeds, sizes, cfg.model.hidden_activation, output, cfg.n_nets)
    return SwarmQNetwork(mlp, cfg.n_uavs, view=view, identity=identity).to(cfg.device)


def make_actor(qnet: SwarmQNetwork, masked: bool) -> QValueActor:
    """The greedy ``QValueActor`` over the swarm's networks (invalid moves masked if ``masked``)."""
    return QValueActor(
        qnet,
        in_keys=[("agents", "observation")],
        spec=Categorical(N_ACTIONS),
        action_space="categorical",
        action_key=("agents", "action"),
        action_value_key=("agents", "action_value"),
        chosen_action_value_key=("agents", "chosen_action_value"),
        action_mask_key=("agents", "action_mask") if masked else None,
    )

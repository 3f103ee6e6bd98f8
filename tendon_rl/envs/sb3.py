"""The gymnasium vector env as a stable-baselines3 ``VecEnv``: SB3's fast path.

stable-baselines3 steps its own ``VecEnv`` API (``DummyVecEnv``/``SubprocVecEnv`` of single
gymnasium envs), not gymnasium's ``VectorEnv``; this adapter gives it the N simulations
of one ``mujoco.batch``:

    from stable_baselines3 import PPO
    from tendon_rl.envs.sb3 import make_vec_env
    venv = make_vec_env("locomotion", num_envs=64, stiffness=5000)
    PPO("MultiInputPolicy", venv).learn(100_000)

It behaves as ``DummyVecEnv`` of ``gymnasium.make(id)`` envs (tested step for step):
SB3's autoreset (a sub-environment that ends is reset in the same step; its last
observation is ``infos[i]["terminal_observation"]``, and ``infos[i]["TimeLimit.truncated"]``
says it was cut by the time limit), float32 rewards, ``seed()`` for the next reset.
Needs stable-baselines3 (``pip install -e '.[bench]'``).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from tendon_rl.envs.gym import ENV_IDS
from tendon_rl.envs.vector import TendonLegVectorEnv


class TendonLegSB3VecEnv(VecEnv):
    """A :class:`tendon_rl.envs.vector.TendonLegVectorEnv` (same-step autoreset) seen
    through SB3's ``VecEnv`` API."""

    def __init__(self, env: TendonLegVectorEnv):
        if env.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError("the SB3 adapter needs a vector env with autoreset_mode=SameStep "
                             f"(SB3 resets in the same step); got {env.autoreset_mode.value}")
        self.env = env
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self._actions = None

    def reset(self):
        obs, _ = self.env.reset(seed=list(self._seeds))
        self.reset_infos = [{"diverged": False} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return OrderedDict(obs)  # what SB3's own VecEnvs return for a Dict space

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, reward, terminated, truncated, infos = self.env.step(self._actions)
        ended = infos.get("_final_obs", np.zeros(self.num_envs, dtype=bool))
        out = []
        for i in range(self.num_envs):
            step_info = infos["final_info"] if ended[i] else infos
            info: dict[str, Any] = {"diverged": bool(step_info["diverged"][i]),
                                    "action_clipped": bool(step_info["action_clipped"][i]),
                                    "TimeLimit.truncated": bool(truncated[i] and not terminated[i])}
            if ended[i]:
                info["terminal_observation"] = infos["final_obs"][i]
                self.reset_infos[i] = {"diverged": False}
            out.append(info)
        return OrderedDict(obs), reward.astype(np.float32), terminated | truncated, out

    def close(self) -> None:
        self.env.close()

    # SB3 asks these of its sub-environments; here there is one batched env.
    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.env, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"cannot set {attr_name!r} per sub-environment of one batched simulation")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        raise AttributeError(f"cannot call {method_name!r} per sub-environment of one batched simulation")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        return [None for _ in range(self.num_envs)]


def make_vec_env(task: str, num_envs: int = 1, stiffness=0.0, **kwargs) -> TendonLegSB3VecEnv:
    """SB3's ``VecEnv`` of ``num_envs`` simulations of ``task`` (babble, cyclical, p2p, walk,
    locomotion) in one ``mujoco.batch``; ``kwargs`` as :class:`TendonLegVectorEnv`'s."""
    if task not in ENV_IDS.values():
        raise ValueError(f"task must be one of {', '.join(ENV_IDS.values())}; got {task!r}")
    return TendonLegSB3VecEnv(TendonLegVectorEnv(task, num_envs=num_envs, stiffness=stiffness,
                                                 autoreset_mode=AutoresetMode.SAME_STEP, **kwargs))

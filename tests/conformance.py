"""The conformance matrix's spec of the bodies and its one view of every interface
(tests/test_conformance.py): each body's actuators as its file has them, and a driver per
interface that resets and steps it by that interface's own API, nothing more."""

from __future__ import annotations

import copy
import pickle

import gymnasium
import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from torchrl.envs import StepCounter, TransformedEnv

import tendon_rl  # noqa: F401  (registers the gymnasium ids)
from tendon_rl.envs import domain, make_env
from tendon_rl.envs.sb3 import make_vec_env

BODIES = ("leg", "myoelbow", "motorfinger", "myofinger", "feedback_leg")
MYO_SIM = ("myoelbow", "motorfinger", "myofinger")  # the bodies read from myo-sim's files
INTERFACES = ("torchrl", "gym", "vector", "sb3", "dm_control")
GYM_IDS = {"cyclical": "tendon_rl/TendonLegCyclical-v0", "p2p": "tendon_rl/TendonLegP2P-v0"}
K = 200.0  # N/m on every tendon
# The spec (README "Other bodies"): each body's actuators in action order, their control
# range, whether they are muscles (an activation state; a motor's activation is its
# control), and the joints tracked; test_conformance checks the myo-sim ones against their files.
ACTUATORS = {
    "leg": (("T0", "T1", "T2"), (0.0, 1.0), True),
    "myoelbow": (("TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"), (0.001, 1.0), True),
    "motorfinger": (("extn", "adabR", "adabL", "mflx", "dflx"), (-1.0, 0.0), False),
    "myofinger": (("extn", "adabR", "adabL", "mflx", "dflx"), (0.0, 1.0), True),
    "feedback_leg": (("T_M0", "T_M1", "T_M2"), (0.0, 1.0), True),
}
FINGER = ("IFadb", "IFmcp", "IFpip", "IFdip")
JOINTS = {"leg": ("hip", "knee"), "myoelbow": ("r_elbow_flex",), "motorfinger": FINGER, "myofinger": FINGER,
          "feedback_leg": ("Hip", "Knee")}
# Each body's control period, s: the paper's 0.01, but the feedback study's leg's 0.005.
CONTROL_DT = {"feedback_leg": 0.005}


def control_dt(body) -> float:
    return CONTROL_DT.get(body, 0.01)
OBS_KEYS = ("joint_pos", "joint_vel", "tendon_length", "tendon_force", "activation", "muscle_force",
            "spring_force", "elastic_energy", "target")


def bounds(body, dtype=np.float32):
    names, (lo, hi), _ = ACTUATORS[body]
    return np.full(len(names), lo, dtype), np.full(len(names), hi, dtype)


def controls(body, steps, n=1, seed=0):
    """In-range controls ``[steps, n, m]``, float32, drawn within the actuators' range."""
    lo, hi = bounds(body)
    return np.random.default_rng(seed).uniform(lo, hi, size=(steps, n, len(lo))).astype(np.float32)


def obs_shapes(body, task="cyclical"):
    nj, m = len(JOINTS[body]), len(ACTUATORS[body][0])
    shapes = {k: (nj,) if k in ("joint_pos", "joint_vel", "target") else (m,) for k in OBS_KEYS}
    if task not in GYM_IDS:
        del shapes["target"]
    return shapes


# One view of every interface --------------------------------------------------------------
# reset() -> {key: [n, ...]}; step(a [n, m]) -> (obs, reward [n], terminated [n], truncated [n],
# clipped [n] or None where the interface reports no clipping). ``limit``: episodes end
# (truncated) after that many steps, by the interface's own means.

class Driver:
    flags = True  # whether the interface reports clipped actions

    def copies(self):
        """A pickled and a deep-copied twin of this driver's env, mid-episode."""
        out = []
        for twin in (pickle.loads(pickle.dumps(self.env)), copy.deepcopy(self.env)):
            d = copy.copy(self)
            d.env = twin
            out.append(d)
        return out


class TorchRL(Driver):
    flags = False  # out of range: an error (clip_actions=False) or clipped silently (True)

    def __init__(self, body, task="cyclical", n=1, seed=0, limit=None, clip_actions=False, rngs=None):
        self.n = n
        self.base = make_env(task, stiffness=K, num_envs=n, seed=seed, body=body, clip_actions=clip_actions)
        if rngs is not None:  # the gymnasium envs' streams, through the env's public API
            self.base.set_streams(range(n), rngs)
        self.env = TransformedEnv(self.base, StepCounter(max_steps=limit)) if limit else self.base

    def _obs(self, td):
        return {k: td[k].numpy().copy() for k in self.base.observation_spec.keys()}

    def reset(self):
        self.td = self.env.reset()
        return self._obs(self.td)

    def step(self, a):
        self.td["action"] = torch.from_numpy(np.asarray(a))
        out, self.td = self.env.step_and_maybe_reset(self.td)  # TorchRL's autoreset of the done ones
        nxt = out["next"]
        return (self._obs(nxt), nxt["reward"][:, 0].numpy().copy(), nxt["terminated"][:, 0].numpy().copy(),
                nxt["truncated"][:, 0].numpy().copy(), None)

    def copies(self):
        out = []
        for d in super().copies():
            d.td = self.td.clone()
            d.base = d.env.base_env if isinstance(d.env, TransformedEnv) else d.env
            out.append(d)
        return out


class Gym(Driver):
    n = 1

    def __init__(self, body, task="cyclical", n=1, seed=0, limit=None):
        assert n == 1
        self.seed = seed
        self.env = gymnasium.make(GYM_IDS[task], body=body, stiffness=K, max_episode_steps=limit)

    def reset(self):
        obs, info = self.env.reset(seed=self.seed)
        assert info == {"diverged": False}
        return {k: v[None] for k, v in obs.items()}

    def step(self, a):
        o, r, term, trunc, info = self.env.step(a[0])
        assert type(r) is float and type(term) is bool and type(trunc) is bool
        return {k: v[None] for k, v in o.items()}, np.array([r]), np.array([term]), np.array([trunc]), \
            np.array([info["action_clipped"]])


class Vector(Driver):
    def __init__(self, body, task="cyclical", n=1, seed=0, limit=None, mode=AutoresetMode.NEXT_STEP):
        self.n, self.seed = n, seed
        self.env = gymnasium.make_vec(GYM_IDS[task], num_envs=n, vectorization_mode="vector_entry_point",
                                      body=body, stiffness=K, max_episode_steps=limit, autoreset_mode=mode)

    def reset(self):
        return self.env.reset(seed=self.seed)[0]

    def step(self, a):
        o, r, term, trunc, infos = self.env.step(a)
        clipped = np.where(infos.get("_action_clipped", False), infos.get("action_clipped", False), False)
        return o, r, term, trunc, clipped


class SB3(Driver):
    def __init__(self, body, task="cyclical", n=1, seed=0, limit=None):
        self.n, self.seed = n, seed
        self.env = make_vec_env(task, num_envs=n, stiffness=K, body=body, max_episode_steps=limit)

    def reset(self):
        self.env.seed(self.seed)
        return dict(self.env.reset())

    def step(self, a):
        self.env.step_async(a)
        o, r, dones, infos = self.env.step_wait()
        truncated = np.array([i["TimeLimit.truncated"] for i in infos])
        # the observation the step reached: SB3 has reset the ended ones, and keeps it in infos
        o = {k: np.stack([infos[i]["terminal_observation"][k] if dones[i] else v[i] for i in range(len(v))])
             for k, v in o.items()}
        return o, r, dones & ~truncated, truncated, np.array([i["action_clipped"] for i in infos])


class DM(Driver):
    n, flags = 1, False  # dm_control clips silently (MuJoCo's ctrlrange), as its suite does

    def __init__(self, body, task="cyclical", n=1, seed=0, limit=None):
        assert n == 1
        self.env = domain.load(task, K, random=seed, body=body,
                               time_limit=None if limit is None else control_dt(body) * limit)

    def reset(self):
        ts = self.env.reset()
        assert ts.first()
        return {k: np.asarray(v)[None] for k, v in ts.observation.items()}

    def step(self, a):
        ts = self.env.step(a[0])
        last = ts.last()
        return ({k: np.asarray(v)[None] for k, v in ts.observation.items()}, np.array([ts.reward]),
                np.array([last and ts.discount == 0.0]), np.array([last and ts.discount == 1.0]), None)


DRIVERS = {"torchrl": TorchRL, "gym": Gym, "vector": Vector, "sb3": SB3, "dm_control": DM}


def assert_same_obs(got, want, what):
    assert list(got) == list(want), f"{what}: keys {list(got)} != {list(want)}"
    for k in want:
        np.testing.assert_array_equal(got[k], want[k], err_msg=f"{what}: {k}")

"""G2P for a batch of independent runs: babble, learn the inverse map, attempt, refine.

A run is (stiffness, seed). :class:`G2P` holds one inverse map per run in one ensemble,
each with its own data, random streams and optimiser state; everything it does, it does
for all runs at once (one batched simulation, one vectorised training). A single run is
a batch of one, and gives the same numbers as inside any batch. Attempts are open loop (the
paper's G2P) or, with ``feedback`` enabled, closed loop (:mod:`tendon_rl.algos.g2p.feedback`).
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict
from tqdm import tqdm

from tendon_rl import seeding, targets
from tendon_rl.algos.babbling import BabblingCollector, ReplayPolicy
from tendon_rl.algos.configs import G2PConfig
from tendon_rl.algos.ensemble import torch_generator
from tendon_rl.algos.g2p.feedback import RECORDED, Gains, closed_loop, gains
from tendon_rl.algos.g2p.inverse_map import InverseMapTrainer, make_inverse_map
from tendon_rl.envs import bodies
from tendon_rl.envs.tasks import Layout
from tendon_rl.errors import ConfigError

OPEN_LOOP_CHUNK = 500  # samples per simulation in one collected batch of an attempt (at most)


def open_loop(activations: np.ndarray, stiffness, seeds, desc: str = "attempts", progress: bool = True,
              **model_options) -> TensorDict:
    """Play ``[N, T, m]`` activations open-loop on the ``air`` leg (or the body named in
    ``model_options``) from the initial pose.

    One batched simulation, driven by a TorchRL ``Collector``; returns ``[N, T]`` with
    ``joint_pos`` (after each sample), ``tendon_length``, ``tendon_force``,
    ``activation`` (the muscles' state), ``muscle_force``, ``spring_force``,
    ``elastic_energy`` and ``diverged``.
    """
    from torchrl.collectors import Collector
    from torchrl.envs import StepCounter, TransformedEnv

    from tendon_rl.envs import make_env

    n, T = activations.shape[:2]
    env = make_env("babble", stiffness=stiffness, num_envs=n, seed=list(seeds), **model_options)
    chunk = max(d for d in range(1, min(OPEN_LOOP_CHUNK, T) + 1) if T % d == 0)
    collector = Collector(TransformedEnv(env, StepCounter()), ReplayPolicy(activations),
                          frames_per_batch=n * chunk, total_frames=n * T,
                          auto_register_policy_transforms=False)
    keys = [*RECORDED, "diverged"]
    parts = [b["next"].select(*keys) for b in tqdm(collector, total=T // chunk, desc=desc, unit="chunk",
                                                   disable=not progress, leave=False)]
    collector.shutdown()
    out = torch.cat(parts, dim=1)
    out["diverged"] = out["diverged"][..., 0].cummax(dim=1).values
    return out


class G2P:
    """A batch of G2P runs, one per (stiffness, seed); seeds pair runs across stiffness.

    ``model_options`` may name a ``body`` (:mod:`tendon_rl.envs.bodies`; the leg by
    default): the map then goes from the kinematics of its n joints (3n) to its m
    actuators' controls, each scaled from its control range to the sigmoid's [0, 1].

    ``cfg.feedback`` enabled: its attempts are closed loop, with the gains of
    :func:`~tendon_rl.algos.g2p.feedback.gains` (:attr:`feedback`). ``model_options`` may
    hold ``model.sensor_delay`` at 0 only: the closed loop's delay is ``feedback.delay``."""

    def __init__(self, cfg: G2PConfig, seeds, progress: bool = True, **model_options):
        from tendon_rl.envs.model import make_model

        self.cfg, self.seeds, self.progress = cfg, list(seeds), progress
        if model_options.pop("sensor_delay", 0):
            raise ConfigError("model.sensor_delay is the observations' delay of an env that a policy observes (PPO, "
                              "SAC); G2P's attempts are delayed by their closed loop's feedback.delay")
        self.model_options = model_options
        model = make_model(**model_options)
        self.layout = Layout.of(model, model_options.get("body", bodies.DEFAULT))
        self.dt = self.layout.body.control_dt(model.opt.timestep)  # the control period of the air tasks
        fb = getattr(cfg, "feedback", None)
        # The gains of the closed loop, every run's; None: open loop.
        self.feedback: Gains | None = (gains(fb, self.layout.body, self.layout.joints, len(self.seeds))
                                       if fb is not None and fb.enabled else None)
        rngs = seeding.generators(self.seeds, len(self.seeds), seeding.MAP)
        inverse_map = make_inverse_map([torch_generator(r) for r in rngs], cfg.hidden,
                                       3 * len(self.layout.joints), len(self.layout.actuators))
        self.trainer = InverseMapTrainer(inverse_map, rngs, lr=cfg.lr, batch_size=cfg.batch_size,
                                         val_fraction=cfg.val_fraction)
        self.data: TensorDict | None = None  # cumulative (kinematics, activation) per run
        self.diverged = np.zeros(len(self.seeds), dtype=bool)

    @property
    def inverse_map(self):
        """The runs' inverse maps (one ensemble, a member per run)."""
        return self.trainer.inverse_map

    @property
    def runs(self) -> int:
        return len(self.seeds)

    def babble(self, stiffness) -> TensorDict:
        """Babble every run at its stiffness; the data becomes each run's cumulative set."""
        c = self.cfg
        collector = BabblingCollector(stiffness, self.seeds, samples=c.babbling_samples,
                                      discard=c.babbling_discard, p_jump=c.p_jump, progress=self.progress,
                                      **self.model_options)
        data = next(iter(collector))
        collector.shutdown()
        self.diverged |= data["diverged"].any(-1).numpy()
        self.data = data.select("kinematics", "activation")
        if self.layout.body.scales_controls:
            self.data["activation"] = self._unit(data["activation"])
        return data

    def _unit(self, controls):
        """Controls scaled from each actuator's control range to [0, 1], the map's outputs."""
        lo, hi = self.layout.ctrlrange[:, 0], self.layout.ctrlrange[:, 1]
        return (controls - torch.as_tensor(lo, dtype=torch.float32)) / torch.as_tensor(hi - lo, dtype=torch.float32)

    def predict(self, kinematics: np.ndarray) -> np.ndarray:
        """The controls ``[R, T, m]`` the maps give for ``[R, T, 3n]`` kinematics."""
        return self.controls(self.trainer.predict(kinematics))

    def controls(self, out: np.ndarray) -> np.ndarray:
        """The controls of the maps' outputs ``out`` (in [0, 1]): each scaled to its actuator's
        control range where the body scales its controls."""
        if not self.layout.body.scales_controls:
            return out
        lo, hi = self.layout.ctrlrange[:, 0], self.layout.ctrlrange[:, 1]
        return (lo + (hi - lo) * out).astype(out.dtype)

    def cyclical_target(self, n_samples: int) -> np.ndarray:
        """The body's cyclical target ``[T, n]`` (:meth:`tendon_rl.envs.bodies.Body.cyclical_target`)
        within each joint's target range."""
        return self.layout.body.cyclical_target(n_samples, self.dt, self.layout.target_range)

    def p2p_target(self, seed: int, n_samples: int, levels: int) -> np.ndarray:
        """The body's point-to-point target of a run seeded ``seed``, within its joints' target ranges."""
        return targets.p2p_target(seed, n_samples, levels, ranges=self.layout.target_range)

    def baseline_rmse(self, target_angles: np.ndarray) -> np.ndarray:
        """RMSE per run and joint ``[R, n]`` of holding the initial posture (qpos0) on the
        targets ``[R, T, n]``: what an attempt has to beat."""
        from tendon_rl.envs.model import make_model

        q0 = make_model(**self.model_options).qpos0[self.layout.leg]
        target = np.asarray(target_angles, dtype=np.float64)
        return targets.rmse(target, np.broadcast_to(q0, target.shape), self.cfg.rmse_skip)

    def fit(self, epochs: int | None = None) -> dict[str, np.ndarray]:
        """Train (or continue training) every map on its cumulative data; MSE per epoch ``[R, epochs]``."""
        epochs = self.cfg.epochs if epochs is None else epochs
        with tqdm(total=epochs, desc="training", unit="epoch", disable=not self.progress, leave=False) as bar:
            return self.trainer.fit(self.data, epochs, progress=bar)

    def attempt(self, target_angles: np.ndarray, stiffness, desc: str = "attempt",
                feedback: Gains | bool | None = None) -> TensorDict:
        """Run each map on its target ``[R, T, n]`` (rad) at its stiffness: open loop, or
        closed loop under ``feedback`` (its :class:`~tendon_rl.algos.g2p.feedback.Gains`;
        None: the config's, :attr:`feedback`; False: open loop whatever the config says).

        Returns the recorded attempt (see :func:`open_loop`) with ``target`` and the
        activations that were applied (``command``); closed loop, the map's inputs too
        (``kinematics``).
        """
        target_angles = np.array(target_angles, dtype=np.float64)  # also makes a broadcast view writable
        feedback = self.feedback if feedback is None else feedback
        if isinstance(feedback, Gains):
            rec = closed_loop(self, target_angles, stiffness, feedback, desc)
            rec["target"] = torch.as_tensor(target_angles, dtype=torch.float32)
        else:
            command = self.predict(targets.kinematics(target_angles, self.dt))
            rec = open_loop(command, stiffness, self.seeds, desc=desc, progress=self.progress, **self.model_options)
            rec["target"] = torch.as_tensor(target_angles, dtype=torch.float32)
            rec["command"] = torch.as_tensor(command, dtype=torch.float32)
        self.diverged |= rec["diverged"].any(-1).numpy()
        return rec

    def rmse(self, attempt: TensorDict) -> np.ndarray:
        """RMSE per run and joint ``[R, n]`` of an attempt, ignoring its first ``rmse_skip``."""
        return targets.rmse(attempt["target"].numpy().astype(np.float64),
                            attempt["joint_pos"].numpy().astype(np.float64), self.cfg.rmse_skip)

    def add_attempt(self, attempt: TensorDict) -> None:
        """Append an attempt's data (recorded kinematics, applied activations) to each run's
        cumulative set, leaving out its first ``refine_drop`` of samples."""
        kin = targets.kinematics(attempt["joint_pos"].numpy().astype(np.float64), self.dt)
        start = int(round(self.cfg.refine_drop * kin.shape[1]))
        command = attempt["command"][:, start:].clone()
        new = TensorDict(kinematics=torch.as_tensor(kin[:, start:], dtype=torch.float32),
                         activation=self._unit(command) if self.layout.body.scales_controls else command,
                         batch_size=[self.runs, kin.shape[1] - start])
        self.data = torch.cat([self.data, new], dim=1)

    def refine(self, attempt: TensorDict) -> dict[str, np.ndarray]:
        """Append the attempt and continue training for ``refine_epochs``."""
        self.add_attempt(attempt)
        return self.fit(self.cfg.refine_epochs)

    def select(self, index) -> "G2P":
        """A new batch of copies of runs ``index`` (maps, optimiser state, data, streams)."""
        index = torch.as_tensor(index)
        out = G2P.__new__(G2P)
        out.cfg, out.dt, out.progress, out.model_options = self.cfg, self.dt, self.progress, self.model_options
        out.layout = self.layout
        out.feedback = None if self.feedback is None else self.feedback.select(index.numpy())
        out.seeds = [self.seeds[i] for i in index.tolist()]
        out.diverged = self.diverged[index.numpy()].copy()
        out.data = None if self.data is None else self.data[index].clone()
        out.trainer = self.trainer.select(index)
        return out

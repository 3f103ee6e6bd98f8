"""The paper's leg as a :class:`~tendon_rl.envs.bodies.Body`: built by :mod:`tendon_rl.envs.model`.

Every rule that is the leg's alone lives here, most of them so that its runs compute what
they did before there were other bodies, bit for bit:

- it has the ``walk`` and ``gantry`` variants (a chassis on sliders, on the floor), so the
  walk and locomotion tasks are its own;
- its control period is its physics step (0.01 s, as published): no frame skip;
- its tracking targets are the published ones: the cyclical ellipse (sampled every control
  step: 0.01 s as published) and postures within :data:`tendon_rl.targets.LEG_RANGES`;
- its controls are muscle activations in [0, 1], used as they are: G2P's map and the
  babbling are not scaled from the control range [0, 1] to [0, 1] (the same in exact
  arithmetic, but a few float operations apart), and recordings log the activations only;
- SAC's policy does not see its tracking target (the other bodies' does);
- it is the paper's body: the published protocols but the stiffness sweep are its own;
- its series-elastic tendons (sliders ``series_T*``) and its chassis (``rootx``, ``rootz``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tendon_rl import targets
from tendon_rl.envs.bodies import Parts, qpos_addresses, refuse_mjcf_fields
from tendon_rl.envs.model import CAMERA, JOINTS, TENDONS, VARIANTS, model_xml

# muscle Ti pulls tendon Ti
LEG = Parts(JOINTS, TENDONS, TENDONS)
PHYSICS_DT = 0.01  # its published timestep, s: 100 Hz


@dataclass(frozen=True)
class Leg:
    """The paper's tendon-driven leg (hip, knee; muscles T0, T1, T2)."""

    name: str = "leg"
    numerics: int = 1
    variants = VARIANTS
    scales_controls = False
    policy_sees_target = False
    published = True
    camera = CAMERA

    def xml(self, variant: str = "air", stiffness=0.0, *, timestep: float | None = None, **options) -> str:
        return model_xml(variant, stiffness, timestep=PHYSICS_DT if timestep is None else timestep, **options)

    def model(self, variant: str = "air", stiffness=0.0, **options) -> mujoco.MjModel:
        return mujoco.MjModel.from_xml_string(self.xml(variant, stiffness, **options))

    def parts(self, model: mujoco.MjModel | None = None) -> Parts:
        return LEG

    def target_range(self, joints, joint_range) -> np.ndarray:
        return np.array(targets.LEG_RANGES, dtype=np.float64)

    def cyclical_target(self, samples: int, dt: float, target_range) -> np.ndarray:
        # The published ellipse, one sample per control step of dt s: 0.01 s (100 Hz) as
        # published; a dm_control env of another control_timestep samples it at that.
        return targets.cyclical(samples, dt)

    def control_dt(self, timestep: float) -> float:
        return float(timestep)

    def chassis(self, model: mujoco.MjModel) -> np.ndarray:
        return qpos_addresses(model, ("rootx", "rootz"))

    def series(self, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
        ids = qpos_addresses(model, (f"series_{t}" for t in TENDONS))
        k = np.array([model.jnt_stiffness[model.joint(f"series_{t}").id] for t in TENDONS]) if len(ids) else np.zeros(0)
        return ids, k


def make(path=None, joints=None, tendons=None, actuators=None, reach=None) -> Leg:
    """The leg of a body config: it takes none of the MJCF bodies' fields."""
    refuse_mjcf_fields("leg", "the leg's are hip, knee and T0, T1, T2",
                       "the other bodies; the leg's targets are the published ones",
                       path, joints, tendons, actuators, reach)
    return Leg()

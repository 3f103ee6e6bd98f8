"""Series-elastic tendons: where they run stable, and how exactly they obey their static law.

    PYTHONPATH=. python tools/series_stability.py

For each integrator, timestep and series stiffness: 30 s of motor babbling at 100 Hz
control (the physics stepped 0.01 / timestep times per control step) and whether it stays
finite; the share of held-joint settles (16 poses x 9 activations) still moving after 4 s
(chatter); and the largest relative error of the static law stretch = muscle force / k.
"""

import itertools
import sys

import mujoco
import numpy as np

from tendon_rl.algos.babbling import babbling_signal
from tendon_rl.envs.model import make_model

K = float(sys.argv[1]) if len(sys.argv) > 1 else 4000.0
POSES = list(itertools.product(np.linspace(-1.0, 1.0, 4), np.linspace(-1.5, 0.0, 4)))
ACTS = [np.array(a) for a in itertools.product((0.2, 0.6, 1.0), repeat=3)][::3]


def babble_is_stable(m, ctrl, sub):
    d = mujoco.MjData(m)
    for u in ctrl:
        d.ctrl[:] = u
        mujoco.mj_step(m, d, sub)
        if not np.isfinite(d.qpos).all() or np.abs(d.qvel).max() > 1e3:
            return False
    return True


def held(m, sub, ks):
    m.dof_damping[:2] = 1e12  # the joints held
    moving, err = 0, 0.0
    for q, a in itertools.product(POSES, ACTS):
        d = mujoco.MjData(m)
        d.qpos[:2], d.ctrl[:] = q, a
        mujoco.mj_step(m, d, 400 * sub)
        mujoco.mj_forward(m, d)
        s = d.qpos[2:]
        if not np.abs(d.qvel[2:]).max() <= 1e-4:  # (NaN counts as moving)
            moving += 1
        else:
            err = max(err, np.abs(s * ks + d.actuator_force).max() / max(1.0, np.abs(d.actuator_force).max()))
    return moving, err


def main():
    ctrl = babbling_signal(np.random.default_rng(0), 3000)
    print(f"parallel K = {K:g} N/m, variant air")
    for integrator, dt in (("discrete", 0.01), ("Euler", 0.01), ("implicitfast", 0.01),
                           ("Euler", 0.002), ("implicitfast", 0.002)):
        for ks in (1e3, 1e4, 1e5, 1e6, 1e7):
            m = make_model("air", K, series_stiffness=ks, integrator=integrator, timestep=dt)
            sub = int(round(0.01 / dt))
            stable = babble_is_stable(m, ctrl, sub)
            moving, err = held(m, sub, ks) if stable else (None, None)
            print(f"{integrator:>12} dt={dt:<6} ks={ks:<8g} babbling 30 s: {'stable' if stable else 'DIVERGED':8}"
                  + (f"  held: {moving}/{len(POSES) * len(ACTS)} still moving, static law max rel error {err:.1e}"
                     if stable else ""))


if __name__ == "__main__":
    main()

"""Random streams: a simulation's draws depend only on its own seed and purpose, not on how
many simulations share the batch or what its neighbours do; different purposes draw
differently."""

import numpy as np
import torch
from tensordict import TensorDict

from tendon_rl import seeding
from tendon_rl.envs import make_env

STREAMS = (seeding.ENV, seeding.BABBLING, seeding.MAP, seeding.TARGETS, seeding.SEARCH, seeding.POLICY)


def _state(env, i):
    s = env.sim.bind("qpos")[i].copy(), env.sim.bind("qvel")[i].copy()
    return np.concatenate(s)


def _reset(env, ids):
    """Reset simulations ``ids`` only, as a collector does when their episodes end."""
    mask = torch.zeros(env.num_envs, 1, dtype=torch.bool)
    mask[ids] = True
    env.reset(TensorDict(_reset=mask, batch_size=env.batch_size))


def test_a_simulations_reset_noise_is_the_same_whatever_num_envs_and_after_a_neighbour_resets():
    alone = make_env("locomotion", stiffness=5000.0, num_envs=1, seed=[7])
    batch = make_env("locomotion", stiffness=[0.0, 5000.0, 20000.0], num_envs=3, seed=[5, 7, 9])
    alone.reset()
    batch.reset()
    first = _state(alone, 0)
    np.testing.assert_array_equal(_state(batch, 1), first)
    for _ in range(3):  # the neighbours reset, again and again: simulation 1's stream is untouched
        _reset(batch, [0, 2])
    _reset(batch, [1])
    _reset(alone, [0])
    np.testing.assert_array_equal(_state(batch, 1), _state(alone, 0))
    assert not np.array_equal(_state(alone, 0), first)  # a new draw
    assert not np.array_equal(_state(batch, 0), _state(batch, 1))  # another seed, another draw


def test_each_purpose_has_its_own_stream_and_seeds_their_own_draws():
    draws = {(s, st): seeding.generators([s], 1, st)[0].random(4) for s in (0, 1, 12) for st in STREAMS}
    assert len({d.tobytes() for d in draws.values()}) == len(draws)
    # Member i's stream depends on its seed alone, not on its batch.
    in_batch = seeding.generators([12, 0, 1], 3, seeding.MAP)
    for i, s in enumerate((12, 0, 1)):
        np.testing.assert_array_equal(in_batch[i].random(4), draws[s, seeding.MAP])
    # One seed for a batch: its members' streams differ from one another.
    spawned = [g.random(4).tobytes() for g in seeding.generators(3, 4, seeding.ENV)]
    assert len(set(spawned)) == 4

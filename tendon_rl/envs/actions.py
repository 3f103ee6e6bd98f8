"""The action rules of a body, in one place every interface asks.

An action holds one control per actuator of the body, in the body's actuator order
(the leg's muscles T0, T1, T2; another body's from its model). :class:`ActionRules` says,
for every interface (the batched TorchRL env, the gymnasium env and vector env, the SB3
adapter, the dm_control domain):

- its **shape**: a wrong one is a ``ValueError`` naming the body's actuators;
- its **range**: each actuator's control range (``actuator_ctrlrange``). The spaces and
  specs hold it as float32 (:attr:`ActionRules.low`, :attr:`ActionRules.high`). "In range"
  means within the control range or within those float32 bounds (where rounding to float32
  widens the range by a hair, the wider): an action drawn from a space, and one MuJoCo does
  not clip, are never reported clipped;
- **clipping**: MuJoCo clips a control to its range (the published runs' ``ctrllimited``);
  :meth:`ActionRules.clipped` says which actions were, :meth:`ActionRules.clip` does it.

    rules = ActionRules(("T0", "T1", "T2"), [[0, 1]] * 3, muscles=True)
    a = rules.check(action, shape=(3,))  # float64, or a ValueError naming T0, T1, T2
    info["action_clipped"] = bool(rules.clipped(a))

:attr:`tendon_rl.envs.tasks.Layout.action_rules` gives a body's rules from its model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class ActionRules:
    """The action rules of one body.

    Args:
      names: the actuators an action drives, in its order.
      ctrlrange: each one's control range ``[m, 2]`` (low, high), as MuJoCo clips to it.
      muscles: whether they are muscles (an activation state each): the messages then say
        "activation per muscle", else "control per actuator".
    """

    names: tuple[str, ...]
    ctrlrange: np.ndarray
    muscles: bool = False
    low: np.ndarray = field(init=False, repr=False)  # float32 [m], the spaces' bounds
    high: np.ndarray = field(init=False, repr=False)
    # (low, high) of the in-range test as Python floats when every actuator has the same
    # range, else None
    common: tuple[float, float] | None = field(init=False, repr=False)
    _bounds: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)  # of the in-range test, float64

    def __post_init__(self):
        names = tuple(self.names)
        try:
            r = np.array(self.ctrlrange, dtype=np.float64).reshape(-1, 2)
        except (TypeError, ValueError):
            r = np.zeros((0, 2))  # refused below
        if not names or len(r) != len(names) or not (np.isfinite(r).all() and (r[:, 0] <= r[:, 1]).all()):
            raise ValueError(f"ctrlrange must hold a finite [low, high] with low <= high for each of the "
                             f"{len(names)} actuators ({', '.join(names)}); got {self.ctrlrange!r}")
        r.flags.writeable = False
        low, high = r[:, 0].astype(np.float32), r[:, 1].astype(np.float32)
        low.flags.writeable = high.flags.writeable = False
        lo, hi = np.minimum(r[:, 0], low), np.maximum(r[:, 1], high)
        same = bool((lo == lo[0]).all() and (hi == hi[0]).all() and (r == r[0]).all())
        for name, value in (("names", names), ("ctrlrange", r), ("low", low), ("high", high),
                            ("common", (float(lo[0]), float(hi[0])) if same else None), ("_bounds", (lo, hi))):
            object.__setattr__(self, name, value)

    @property
    def size(self) -> int:
        """Controls per action: one per actuator."""
        return len(self.names)

    # What the messages call things.
    @property
    def _kinds(self) -> str:
        return "activations" if self.muscles else "controls"

    @property
    def _per(self) -> str:
        return "one activation per muscle" if self.muscles else "one control per actuator"

    def _range_words(self) -> str:
        if self.common is None:
            return "their control range"
        return f"[{self.ctrlrange[0, 0]:g}, {self.ctrlrange[0, 1]:g}]"

    def check(self, action, shape: tuple[int, ...] | None = None, clip: bool = True) -> np.ndarray:
        """``action`` as float64, or a one-line ``ValueError`` before anything is stepped.

        ``shape``: the shape wanted (``(m,)``, or ``(N, m)`` for N simulations); None: any
        leading axes, :attr:`size` in the last. NaN or Inf is an error, and so is a value
        out of range (:meth:`in_range`) unless ``clip`` (then MuJoCo clips it).
        """
        a = np.asarray(action, dtype=np.float64)
        names = ", ".join(self.names)
        if shape is not None and a.shape != tuple(shape):
            per_sim = f" for each of {shape[0]} simulations" if len(shape) > 1 else ""
            raise ValueError(f"action must have shape {tuple(shape)}: {self._per} ({names}){per_sim}; "
                             f"got shape {a.shape}")
        if shape is None and (a.ndim == 0 or a.shape[-1] != self.size):
            what = "muscle activations" if self.muscles else "actuator controls"
            raise ValueError(f"action must have {self.size} {what} ({names}) in its last axis; got shape {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action contains NaN or Inf; {self._kinds} must be finite numbers in "
                             f"{self._range_words()}")
        if not clip and not self.in_range(a):
            if self.common is not None:
                words = self._range_words()
                raise ValueError(f"action holds {self._kinds} outside {words} (from {a.min():.4g} to {a.max():.4g}); "
                                 f"{self._kinds} must be in {words}, or make the env with clip_actions=True to have "
                                 f"them clipped to the {'muscles' if self.muscles else 'actuators'}' control range")
            ranges = ", ".join(f"{n} [{lo:g}, {hi:g}]" for n, (lo, hi) in zip(self.names, self.ctrlrange))
            raise ValueError(f"action holds {self._kinds} outside the actuators' control range ({ranges}); make the "
                             "env with clip_actions=True to have them clipped to it")
        return a

    def in_range(self, action: np.ndarray) -> bool:
        """Whether every control of ``action`` (``[..., m]``) is in range; NaN never is."""
        if self.common is not None:  # two comparisons of scalars: a step's check costs little
            low, high = self.common
            return bool(low <= action.min() and action.max() <= high)
        low, high = self._bounds
        return bool((action >= low).all() and (action <= high).all())

    def clipped(self, action: np.ndarray) -> np.ndarray:
        """Which actions of ``action`` (``[..., m]``) are clipped: those with a control out of
        range (:meth:`in_range`), bool ``[...]``; NaN counts as clipped."""
        a = np.asarray(action)
        low, high = self._bounds
        return ~((a >= low) & (a <= high)).all(axis=-1)

    def clip(self, action: np.ndarray) -> np.ndarray:
        """``action`` clipped to the control ranges, as MuJoCo clips a control (float64)."""
        return np.clip(np.asarray(action, dtype=np.float64), self.ctrlrange[:, 0], self.ctrlrange[:, 1])

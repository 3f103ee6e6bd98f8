"""The inverse map of G2P: kinematics (6; 3n) -> muscle activations (3; m), and its training.

An ensemble of E independent maps lives in stacked parameters ``[E, ...]`` and runs as
batched matrix products: member e reads ``x[e]`` and writes ``y[e]``. Each member has
its own data, split, shuffling and Adam state (Adam is elementwise, and the loss is the
sum of the members' losses, so no gradient or statistic mixes members): a member is
trained exactly as it would be alone (tested), and E = 1 is a single map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tensordict import NestedKey, TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.objectives import LossModule

from tendon_rl.algos.common import single_threaded
from tendon_rl.algos.ensemble import EnsembleMLP, torch_generator, tree_sum


def make_inverse_map(generators: list[torch.Generator], hidden: int = 15, inputs: int = 6,
                     outputs: int = 3) -> TensorDictModule:
    """The inverse map(s), 6 -> hidden (ReLU) -> 3 (sigmoid), Glorot-uniform weights and zero
    biases, no normalisation, as a TensorDictModule: ``kinematics`` -> ``activation_pred``,
    batch ``[E, B]``. A body of n joints and m actuators: 3n -> hidden -> m."""
    return TensorDictModule(EnsembleMLP(generators, (inputs, hidden, outputs), activation="relu", output="sigmoid"),
                            in_keys=["kinematics"], out_keys=["activation_pred"])


class InverseMapLoss(LossModule):
    """MSE between predicted and applied activations, per member, summed over members.

    Writes ``loss_inverse_map`` (what to minimise) and ``mse`` (``[E]``, detached: each
    member's mean squared error over the batch, as Keras' ``mse``).
    """

    @dataclass
    class _AcceptedKeys:
        """Keys of the data: the map's input, the applied activations, its prediction."""

        kinematics: NestedKey = "kinematics"
        activation: NestedKey = "activation"
        prediction: NestedKey = "activation_pred"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    out_keys = ["loss_inverse_map", "mse"]

    def __init__(self, inverse_map: TensorDictModule):
        super().__init__()
        self.inverse_map = inverse_map

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        pred = self.inverse_map(tensordict.select(self.tensor_keys.kinematics))[self.tensor_keys.prediction]
        err = (pred - tensordict[self.tensor_keys.activation]) ** 2
        mse = tree_sum(err.reshape(len(err), -1), 1)[:, 0] / err[0].numel()  # (a fixed order: see tree_sum)
        return TensorDict(loss_inverse_map=mse.sum(), mse=mse.detach())


class InverseMapTrainer:
    """Trains an ensemble of inverse maps, each member on its own data, per the protocol.

    Adam (lr 0.01), minibatches of 32 reshuffled every epoch, a random train/validation
    split made anew at every :meth:`fit`; the optimiser state carries on between fits
    (refinement continues training). ``rngs`` is one numpy generator per member. Its torch
    work runs on one thread, whoever calls it (with the ensemble's exact kernel, a member's
    numbers are then those it has alone, on any thread count).
    """

    def __init__(self, inverse_map: TensorDictModule, rngs: list[np.random.Generator], lr: float = 0.01,
                 batch_size: int = 32, val_fraction: float = 0.2):
        self.inverse_map = inverse_map
        self.loss = InverseMapLoss(inverse_map)
        self.optimizer = torch.optim.Adam(inverse_map.parameters(), lr=lr, betas=(0.9, 0.999), eps=1e-8)
        self.generators = [torch_generator(r) for r in rngs]
        self.batch_size, self.val_fraction = batch_size, val_fraction

    def _permutations(self, n: int) -> torch.Tensor:
        return torch.stack([torch.randperm(n, generator=g) for g in self.generators])

    def fit(self, data: TensorDictBase, epochs: int, progress=None) -> dict[str, np.ndarray]:
        """Train every member for ``epochs`` on its own data ``[E, N]``.

        Returns ``train_mse`` (mean over each epoch's minibatches) and ``val_mse`` (after
        each epoch), both ``[E, epochs]``.
        """
        with single_threaded():
            return self._fit(data, epochs, progress)

    def _fit(self, data: TensorDictBase, epochs: int, progress) -> dict[str, np.ndarray]:
        E, n = data.batch_size
        rows = torch.arange(E)[:, None]
        split = self._permutations(n)
        n_train = int(round((1 - self.val_fraction) * n))
        train = data[rows, split[:, :n_train]]
        val = data[rows, split[:, n_train:]]
        train_mse, val_mse = np.zeros((E, epochs)), np.zeros((E, epochs))
        for epoch in range(epochs):
            # Shuffle each member's training set once per epoch; minibatches are then views.
            shuffled = train[rows, self._permutations(n_train)]
            x, y = shuffled["kinematics"], shuffled["activation"]
            total, batches = torch.zeros(E), 0
            for start in range(0, n_train, self.batch_size):
                xb, yb = x[:, start:start + self.batch_size], y[:, start:start + self.batch_size]
                out = self.loss(TensorDict(kinematics=xb, activation=yb, batch_size=xb.shape[:2]))
                self.optimizer.zero_grad(set_to_none=True)
                out["loss_inverse_map"].backward()
                self.optimizer.step()
                total += out["mse"]
                batches += 1
            train_mse[:, epoch] = (total / batches).numpy()
            with torch.no_grad():
                val_mse[:, epoch] = self.loss(val)["mse"].numpy()
            if progress is not None:
                progress.update(1)
        return {"train_mse": train_mse, "val_mse": val_mse}

    def select(self, index) -> "InverseMapTrainer":
        """A trainer of copies of members ``index`` (a member may be copied several times):
        their parameters, Adam state and shuffling streams, each carrying on as its source would."""
        index = torch.as_tensor(index)
        src = self.inverse_map.module
        out = InverseMapTrainer.__new__(InverseMapTrainer)
        out.batch_size, out.val_fraction = self.batch_size, self.val_fraction
        out.inverse_map = make_inverse_map([torch.Generator() for _ in range(len(index))], src.sizes[1],
                                           src.sizes[0], src.sizes[-1])
        out.loss = InverseMapLoss(out.inverse_map)
        out.optimizer = torch.optim.Adam(out.inverse_map.parameters(), **{
            k: v for k, v in self.optimizer.param_groups[0].items() if k in ("lr", "betas", "eps")})
        with torch.no_grad():
            for dst, p in zip(out.inverse_map.parameters(), src.parameters()):
                dst.copy_(p[index])
                state = self.optimizer.state.get(p)
                if state:
                    out.optimizer.state[dst] = {k: v[index].clone() if v.dim() else v.clone()
                                                for k, v in state.items()}
        out.generators = []
        for i in index.tolist():
            out.generators.append(torch.Generator())
            out.generators[-1].set_state(self.generators[i].get_state())
        return out

    @torch.no_grad()
    def predict(self, kinematics: np.ndarray) -> np.ndarray:
        """Activations ``[E, T, 3]`` the maps give for kinematics ``[E, T, 6]``."""
        td = TensorDict(kinematics=torch.as_tensor(kinematics, dtype=torch.float32),
                        batch_size=kinematics.shape[:2])
        with single_threaded():
            return self.inverse_map(td)["activation_pred"].numpy()

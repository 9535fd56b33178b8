"""An inverse-dynamics model: which action took the env from s to s' (not in the paper).

WayEx's demonstration holds states only. To put the demo's own transitions into the replay buffer
(:mod:`wayex.algorithms.inferred_demo_replay`), their actions are inferred by a model fitted to the
agent's own transitions, as in behavioural cloning from observation (Torabi et al., IJCAI 2018,
"BCO"). The demo's recorded actions, where a file has them, are never read for this.

The model is ``a = tanh(MLP([s, s' - s]))``, on inputs standardised by the statistics of the data
it was last fitted to, trained by mean squared error on actions in the algorithm's [-1, 1] scale.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch as th
from torch import nn


class InverseDynamicsModel:
    """``a = f(s, s' - s)``, fitted by regression on transitions ``(s, a, s')``.

    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> s = rng.normal(size=(2000, 3)).astype(np.float32)
    >>> a = rng.uniform(-1, 1, size=(2000, 2)).astype(np.float32)
    >>> s_next = s + 0.1 * np.concatenate([a, a[:, :1]], axis=1)  # the action moves the state
    >>> model = InverseDynamicsModel(obs_dim=3, action_dim=2, net_arch=(64, 64), seed=0)
    >>> loss = model.fit(s, s_next, a, steps=1500, batch_size=128)
    >>> bool(np.abs(model.predict(s[:100], s_next[:100]) - a[:100]).mean() < 0.1)
    True

    :param obs_dim: size of an observation.
    :param action_dim: size of an action.
    :param net_arch: hidden layer sizes.
    :param learning_rate: Adam's step size.
    :param device: torch device of the network.
    :param seed: seed of the initial weights and of the minibatch draws.
    """

    def __init__(
        self,
        *,
        obs_dim: int,
        action_dim: int,
        net_arch: Sequence[int] = (256, 256),
        learning_rate: float = 1e-3,
        device: str | th.device = "cpu",
        seed: int | None = None,
    ) -> None:
        if obs_dim < 1 or action_dim < 1:
            raise ValueError(f"obs_dim and action_dim must be >= 1, got {obs_dim} and {action_dim}")
        if not net_arch or any(int(n) < 1 for n in net_arch):
            raise ValueError(f"net_arch needs positive layer sizes, got {tuple(net_arch)}")
        if not learning_rate > 0:
            raise ValueError(f"learning_rate must be > 0, got {learning_rate}")
        self.obs_dim = int(obs_dim)
        self.action_dim = int(action_dim)
        self.device = th.device(device)
        generator = th.Generator().manual_seed(0 if seed is None else int(seed))
        layers: list[nn.Module] = []
        width = 2 * self.obs_dim
        for size in net_arch:
            layers += [nn.Linear(width, int(size)), nn.ReLU()]
            width = int(size)
        layers += [nn.Linear(width, self.action_dim), nn.Tanh()]
        self.network = nn.Sequential(*layers)
        with th.no_grad():  # seeded initial weights, whatever torch's global generator holds
            for parameter in self.network.parameters():
                bound = 1.0 / np.sqrt(parameter.shape[-1]) if parameter.ndim > 1 else 0.05
                parameter.copy_(th.empty(parameter.shape).uniform_(-bound, bound, generator=generator))
        self.network.to(self.device)
        self.optimizer = th.optim.Adam(self.network.parameters(), lr=learning_rate)
        self._rng = np.random.default_rng(seed)
        self._input_mean = np.zeros(2 * self.obs_dim, dtype=np.float32)
        self._input_std = np.ones(2 * self.obs_dim, dtype=np.float32)
        self.fitted = False

    def _inputs(self, observations: np.ndarray, next_observations: np.ndarray) -> np.ndarray:
        obs = np.asarray(observations, dtype=np.float32).reshape(-1, self.obs_dim)
        nxt = np.asarray(next_observations, dtype=np.float32).reshape(-1, self.obs_dim)
        return np.concatenate([obs, nxt - obs], axis=1)

    def _check(self, name: str, array: np.ndarray, width: int) -> np.ndarray:
        array = np.asarray(array, dtype=np.float32)
        if array.ndim != 2 or array.shape[1] != width:
            raise ValueError(f"{name} must have shape (N, {width}), got {array.shape}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name} holds NaN or infinite values")
        return array

    def fit(self, observations: np.ndarray, next_observations: np.ndarray, actions: np.ndarray, *, steps: int, batch_size: int = 256) -> float:
        """Train on the transitions given, from the current weights.

        The inputs are standardised anew by these transitions' statistics: a refit on a grown
        buffer follows its spread.

        :param observations: s, shape (N, obs_dim).
        :param next_observations: s', shape (N, obs_dim).
        :param actions: a in [-1, 1], shape (N, action_dim).
        :param steps: gradient steps.
        :param batch_size: transitions per step (at most N).
        :return: the mean squared error over the last tenth of the steps.
        """
        obs = self._check("observations", observations, self.obs_dim)
        nxt = self._check("next_observations", next_observations, self.obs_dim)
        act = self._check("actions", actions, self.action_dim)
        if not len(obs) == len(nxt) == len(act) or len(obs) == 0:
            raise ValueError(f"fit needs as many observations, next observations and actions (> 0), got {len(obs)}, {len(nxt)}, {len(act)}")
        if steps < 1 or batch_size < 1:
            raise ValueError(f"steps and batch_size must be >= 1, got {steps} and {batch_size}")
        inputs = self._inputs(obs, nxt)
        self._input_mean = inputs.mean(axis=0)
        # a constant input (a fixed goal) carries nothing: keep it at 0 rather than dividing by 0
        self._input_std = np.maximum(inputs.std(axis=0), 1e-6)
        x_all = th.as_tensor((inputs - self._input_mean) / self._input_std, device=self.device)
        y_all = th.as_tensor(np.clip(act, -1.0, 1.0), device=self.device)
        batch = min(int(batch_size), len(obs))
        tail = max(1, steps // 10)
        losses: list[float] = []
        self.network.train()
        for step in range(int(steps)):
            rows = th.as_tensor(self._rng.integers(0, len(obs), size=batch), device=self.device)
            loss = nn.functional.mse_loss(self.network(x_all[rows]), y_all[rows])
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
            if step >= steps - tail:
                losses.append(float(loss.detach()))
        self.fitted = True
        return float(np.mean(losses))

    def predict(self, observations: np.ndarray, next_observations: np.ndarray) -> np.ndarray:
        """The inferred actions, in [-1, 1], shape (N, action_dim).

        :param observations: s, shape (N, obs_dim).
        :param next_observations: s', shape (N, obs_dim).
        :raises RuntimeError: before the first :meth:`fit`.
        """
        if not self.fitted:
            raise RuntimeError("the inverse-dynamics model has not been fitted yet: call fit() first")
        obs = self._check("observations", observations, self.obs_dim)
        nxt = self._check("next_observations", next_observations, self.obs_dim)
        x = th.as_tensor((self._inputs(obs, nxt) - self._input_mean) / self._input_std, device=self.device)
        self.network.eval()
        with th.no_grad():
            return self.network(x).cpu().numpy().astype(np.float32)

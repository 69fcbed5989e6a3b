r"""Policy networks.

A policy :math:`\pi_\phi(a \mid s)` for ``n`` discrete actions maps an
observation to ``n`` logits :math:`f_\phi(s)`, and
:math:`\pi_\phi(\cdot \mid s) = \operatorname{softmax}(f_\phi(s))`.

=================  ================  ====================================
tensor             shape             meaning
=================  ================  ====================================
``obs``            ``(B, obs_dim)``  a batch of observations :math:`s`
``logits``         ``(B, n)``        :math:`f_\phi(s)`
``log_prob``       ``(B,)``          :math:`\log \pi_\phi(a \mid s)`
=================  ================  ====================================

>>> import torch
>>> policy = CategoricalPolicy(obs_dim=4, n_actions=2)
>>> policy
CategoricalPolicy(obs_dim=4, n_actions=2, hidden=(16, 16))
>>> policy(torch.zeros(3, 4)).shape
torch.Size([3, 2])
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from rlcourse.errors import ConfigError

__all__ = ["mlp", "CategoricalPolicy", "NumpyActor", "check_hidden"]


def check_hidden(hidden: Sequence[int]) -> tuple[int, ...]:
    """Return ``hidden`` as a tuple of positive ints, or raise :class:`ConfigError`."""
    if isinstance(hidden, int):
        hidden = (hidden,)
    hidden = tuple(hidden)
    if not hidden or any(not isinstance(h, (int, np.integer)) or h <= 0 for h in hidden):
        raise ConfigError(f"hidden sizes must be positive integers, got {hidden}")
    return tuple(int(h) for h in hidden)


def mlp(sizes: Sequence[int], activation: type[nn.Module] = nn.Tanh) -> nn.Sequential:
    """Linear layers of the given sizes with ``activation`` between them (none after the last).

    >>> mlp([4, 16, 16, 2])
    Sequential(
      (0): Linear(in_features=4, out_features=16, bias=True)
      (1): Tanh()
      (2): Linear(in_features=16, out_features=16, bias=True)
      (3): Tanh()
      (4): Linear(in_features=16, out_features=2, bias=True)
    )
    """
    layers: list[nn.Module] = []
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(n_in, n_out))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


class CategoricalPolicy(nn.Module):
    r"""A softmax policy :math:`\pi_\phi(a \mid s) = \operatorname{softmax}(f_\phi(s))_a`.

    The reference design of the book: three linear layers with tanh between
    them and 16 hidden units, ``obs_dim -> 16 -> 16 -> n_actions``.

    Args:
        obs_dim: size of the observation vector.
        n_actions: number of discrete actions.
        hidden: sizes of the hidden layers.
    """

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int] = (16, 16)):
        super().__init__()
        self.obs_dim, self.n_actions, self.hidden = int(obs_dim), int(n_actions), check_hidden(hidden)
        self.net = mlp([self.obs_dim, *self.hidden, self.n_actions])

    def extra_repr(self) -> str:  # shown by repr(policy) instead of the layers
        return ""

    def __repr__(self) -> str:
        return f"CategoricalPolicy(obs_dim={self.obs_dim}, n_actions={self.n_actions}, hidden={self.hidden})"

    @property
    def kwargs(self) -> dict:
        """The constructor arguments, enough to rebuild the network from a checkpoint."""
        return {"obs_dim": self.obs_dim, "n_actions": self.n_actions, "hidden": list(self.hidden)}

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Logits :math:`f_\\phi(s)`, shape ``(B, n_actions)`` for ``obs`` of shape ``(B, obs_dim)``."""
        return self.net(obs)

    def log_prob(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        r""":math:`\log \pi_\phi(a_t \mid s_t)`, shape ``(B,)``, for ``obs`` ``(B, obs_dim)`` and ``actions`` ``(B,)``."""
        log_probs = torch.log_softmax(self(obs), dim=-1)
        return log_probs.gather(-1, actions.long().unsqueeze(-1)).squeeze(-1)

    @torch.no_grad()
    def sample(self, obs: np.ndarray, generator: torch.Generator | None = None) -> np.ndarray:
        """Draw :math:`a \\sim \\pi_\\phi(\\cdot \\mid s)` for a batch of observations ``(B, obs_dim)``; returns ``(B,)`` ints."""
        probs = torch.softmax(self(torch.as_tensor(obs, dtype=torch.float32)), dim=-1)
        return torch.multinomial(probs, 1, generator=generator).squeeze(-1).numpy()

    @torch.no_grad()
    def mode(self, obs: np.ndarray) -> np.ndarray:
        """The most probable action for each observation of a batch ``(B, obs_dim)``; returns ``(B,)`` ints."""
        return self(torch.as_tensor(obs, dtype=torch.float32)).argmax(-1).numpy()

    def numpy_actor(self) -> NumpyActor:
        """A NumPy snapshot of this policy for acting fast; take a new one after each update."""
        return NumpyActor(self.net)


_NUMPY_ACTIVATIONS = {nn.Tanh: np.tanh, nn.ReLU: lambda x: np.maximum(x, 0.0)}


class NumpyActor:
    r"""A NumPy copy of a policy network's forward pass, for acting one step at a time.

    Acting needs no gradient, and for a network this small PyTorch's fixed cost
    per call (building tensors, dispatching each layer) is several times the
    arithmetic. A rollout therefore acts with this snapshot of the weights and
    leaves PyTorch for the update, where a whole episode goes through the network
    in one batched, differentiable pass. The snapshot does not follow later
    changes of the network: take a new one after each optimizer step.

    >>> policy = CategoricalPolicy(4, 2)
    >>> actor = policy.numpy_actor()
    >>> obs = np.array([0.1, -0.2, 0.03, 0.4], dtype=np.float32)
    >>> bool(np.allclose(actor.logits(obs), policy(torch.as_tensor(obs)).detach().numpy(), atol=1e-6))
    True
    >>> actor.sample(obs, np.random.default_rng(0)) in (0, 1)
    True
    """

    def __init__(self, net: nn.Sequential):
        self.layers: list = []
        for module in net:
            if isinstance(module, nn.Linear):
                self.layers.append((module.weight.detach().numpy().T.copy(), module.bias.detach().numpy().copy()))
            elif type(module) in _NUMPY_ACTIVATIONS:
                self.layers.append(_NUMPY_ACTIVATIONS[type(module)])
            else:
                raise TypeError(f"NumpyActor supports Linear, Tanh and ReLU layers, not {type(module).__name__}")

    def logits(self, obs: np.ndarray) -> np.ndarray:
        """:math:`f_\phi(s)` for one observation ``(obs_dim,)`` or a batch ``(B, obs_dim)``."""
        x = np.asarray(obs, dtype=np.float32)
        for layer in self.layers:
            x = x @ layer[0] + layer[1] if isinstance(layer, tuple) else layer(x)
        return x

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> int:
        """Draw :math:`a \sim \pi_\phi(\cdot \mid s)` for one observation ``(obs_dim,)``, by inverting the CDF."""
        logits = self.logits(obs)
        cdf = np.cumsum(np.exp(logits - logits.max()))
        return min(int(np.searchsorted(cdf, rng.random() * cdf[-1], side="right")), len(cdf) - 1)

    def mode(self, obs: np.ndarray) -> np.ndarray:
        """The most probable action: an int for one observation, ``(B,)`` ints for a batch."""
        return self.logits(obs).argmax(-1)

r"""Policy and value networks.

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

from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import numpy as np
import torch
from torch import nn

from rlcourse.errors import ConfigError
from rlcourse.validation import MAX_LAYERS, check_flag, check_hidden, check_memory, check_non_negative, check_positive
from rlcourse.returns import merge_moments

__all__ = ["mlp", "CategoricalPolicy", "NumpyActor", "ObsNormalizer", "ActorCritic", "gsde_std", "gsde_noise",
           "QNetwork", "PolicyValueNet", "denormals_flushed", "NumpyTanhActor", "DeterministicActor",
           "SquashedGaussianActor", "BoundedActor", "QCritics"]


BYTES_PER_PARAMETER = 16
"""What training costs per parameter: float32 weights, their gradients, and Adam's two moments."""


def check_network_memory(parameters: int, fix: str) -> int:
    """Refuse a network of ``parameters`` weights whose training (:data:`BYTES_PER_PARAMETER` each) needs more
    than half the memory free now (:func:`rlcourse.validation.check_memory`), before anything is allocated.

    >>> check_network_memory(10**12, "use smaller hidden sizes")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    rlcourse.errors.ConfigError: a network of 1000000000000 parameters needs 16000.0 GB...
    """
    check_memory(f"a network of {parameters} parameters", parameters * BYTES_PER_PARAMETER, fix)
    return parameters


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

    The network must fit in memory (``check_network_memory``), so that ``--hidden 1000000,1000000`` is a
    one-line error rather than an allocator's failure.
    """
    sizes = [check_positive("a layer size", n) for n in sizes]
    check_network_memory(sum((n_in + 1) * n_out for n_in, n_out in zip(sizes[:-1], sizes[1:])),
                         "use smaller hidden sizes (--hidden)")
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
        self.obs_dim, self.n_actions, self.hidden = int(obs_dim), int(n_actions), check_hidden("hidden", hidden)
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
    >>> logits = policy(torch.as_tensor(obs)).detach().numpy()
    >>> bool(np.allclose(actor.logits(obs), logits, atol=1e-6))
    True
    >>> actor.sample(obs, np.random.default_rng(0)) in (0, 1)
    True
    """

    def __init__(self, net: nn.Sequential, obs_norm: ObsNormalizer | None = None, continuous: bool = False):
        self.continuous = continuous
        self.norm = None
        if obs_norm is not None:
            std = np.sqrt(obs_norm.var.numpy() + obs_norm.eps)
            self.norm = (obs_norm.mean.numpy().astype(np.float32), std.astype(np.float32), obs_norm.clip)
        self.layers: list = []
        for module in net:
            if isinstance(module, nn.Linear):
                self.layers.append((module.weight.detach().numpy().T.copy(), module.bias.detach().numpy().copy()))
            elif type(module) in _NUMPY_ACTIVATIONS:
                self.layers.append(_NUMPY_ACTIVATIONS[type(module)])
            else:
                raise TypeError(f"NumpyActor supports Linear, Tanh and ReLU layers, not {type(module).__name__}")

    def logits(self, obs: np.ndarray) -> np.ndarray:
        r""":math:`f_\phi(s)` for one observation ``(obs_dim,)`` or a batch ``(B, obs_dim)``."""
        x = np.asarray(obs, dtype=np.float32)
        if self.norm is not None:
            mean, std, clip = self.norm
            x = np.clip((x - mean) / std, -clip, clip)
        for layer in self.layers:
            x = x @ layer[0] + layer[1] if isinstance(layer, tuple) else layer(x)
        return x

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> int:
        r"""Draw :math:`a \sim \pi_\phi(\cdot \mid s)` for one observation ``(obs_dim,)``, by inverting the CDF."""
        logits = self.logits(obs)
        cdf = np.cumsum(np.exp(logits - logits.max()))
        return min(int(np.searchsorted(cdf, rng.random() * cdf[-1], side="right")), len(cdf) - 1)

    def mode(self, obs: np.ndarray) -> np.ndarray:
        """The most probable action (the mean, for a Gaussian actor), for one observation or a batch."""
        out = self.logits(obs)
        return out if self.continuous else out.argmax(-1)


class ObsNormalizer(nn.Module):
    r"""Running standardization of observations, :math:`(s - \mu) / \sqrt{\sigma^2 + \epsilon}`, clipped to ``[-clip, clip]``.

    The running mean and variance are buffers, so they are saved in checkpoints
    with the weights and an evaluation sees exactly the transform training used.
    :meth:`~rlcourse.nets.ObsNormalizer.update` merges a batch's statistics (:func:`rlcourse.returns.merge_moments`).

    >>> norm = ObsNormalizer(2)
    >>> norm.update(np.array([[0.0, 10.0], [2.0, 30.0]]))
    >>> norm(torch.tensor([[1.0, 20.0]]))
    tensor([[0., 0.]])
    """

    def __init__(self, obs_dim: int, clip: float = 10.0, eps: float = 1e-8):
        super().__init__()
        self.clip, self.eps = clip, eps
        self.register_buffer("mean", torch.zeros(obs_dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(obs_dim, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(eps, dtype=torch.float64))

    def update(self, batch: np.ndarray) -> None:
        """Merge the statistics of ``batch`` ``(..., obs_dim)`` into the running mean and variance."""
        batch = torch.as_tensor(np.asarray(batch, dtype=np.float64).reshape(-1, self.mean.shape[0]))
        mean, var, count = merge_moments(self.mean, self.var, self.count, batch.mean(0),
                                         batch.var(0, unbiased=False), batch.shape[0])
        self.mean.copy_(mean)
        self.var.copy_(var)
        self.count.copy_(count)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        std = torch.sqrt(self.var + self.eps).to(obs.dtype)
        return ((obs - self.mean.to(obs.dtype)) / std).clamp(-self.clip, self.clip)


def orthogonal_(module: nn.Module, gain: float) -> nn.Module:
    """Orthogonal weights with ``gain`` and zero biases for every Linear layer of ``module``."""
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            nn.init.orthogonal_(layer.weight, gain)
            nn.init.zeros_(layer.bias)
    return module


class ActorCritic(nn.Module):
    r"""An actor :math:`\pi_\phi(a \mid s)` and a critic :math:`V_\theta(s)`, two separate tanh MLPs.

    Discrete actions: the actor outputs logits, :math:`\pi = \operatorname{softmax}`.
    Continuous actions: the actor outputs the mean :math:`\mu_\phi(s)` of a diagonal
    Gaussian whose log standard deviation is a learned vector that does not depend
    on the state (``log_std``, shape ``(act_dim,)``), as in the PPO paper; sampled
    actions are clipped to the action bounds by the rollout, not here.

    With ``gsde=True`` the exploration is generalized state-dependent (gSDE, Raffin
    et al., 2022): the noise is a linear function of the actor's last hidden
    features :math:`z(s)`, shape ``(latent,)``, through a random matrix
    :math:`\Theta` whose entries are drawn from :math:`\mathcal{N}(0, \sigma_{jk}^2)`
    and kept for several steps (:meth:`reset_noise`),

    .. math::

        a = \mu_\phi(s) + z(s)^\top \Theta, \qquad
        \pi_\phi(a_k \mid s) = \mathcal{N}\Big(a_k;\, \mu_{\phi,k}(s),\;
        \textstyle\sum_j z_j(s)^2 \sigma_{jk}^2 + \epsilon\Big),

    so that nearby states get nearby noise (smooth, temporally correlated
    exploration) and the spread depends on the state. ``log_std`` is then the
    matrix :math:`\log\sigma`, shape ``(latent, act_dim)``; as in
    Stable-Baselines3, the variance does not backpropagate into :math:`z`.

    ===================  =============================================  =======================================
    call                 shapes                                         meaning
    ===================  =============================================  =======================================
    ``value(obs)``       ``(B, obs_dim) -> (B,)``                       :math:`V_\theta(s)`
    ``dist(obs)``        ``(B, obs_dim)``                               a torch ``Distribution`` over actions
    ``log_prob(d, a)``   ``a: (B,)`` or ``(B, act_dim)`` -> ``(B,)``    :math:`\log\pi_\phi(a \mid s)`
    ===================  =============================================  =======================================

    Args:
        obs_dim: observation size.
        n_actions: number of discrete actions, or ``None`` for continuous.
        act_dim: size of a continuous action, or ``None`` for discrete.
        hidden: hidden sizes of both networks (the reference design: ``(64, 64)``).
        orthogonal_init: orthogonal weights (gain :math:`\sqrt 2`, 0.01 for the actor's
            output, 1 for the critic's) instead of PyTorch's default.
        normalize_obs: standardize observations with running statistics (:class:`ObsNormalizer`).
        log_std_init: initial log standard deviation of a Gaussian actor (each entry of
            :math:`\log\sigma` with gSDE).
        gsde: generalized state-dependent exploration for continuous actions.

    >>> agent = ActorCritic(obs_dim=3, act_dim=1)
    >>> d = agent.dist(torch.zeros(5, 3))
    >>> (agent.log_prob(d, torch.zeros(5, 1)).shape,
    ...  agent.value(torch.zeros(5, 3)).shape)
    (torch.Size([5]), torch.Size([5]))
    """

    def __init__(self, obs_dim: int, n_actions: int | None = None, act_dim: int | None = None,
                 hidden: Sequence[int] = (64, 64), orthogonal_init: bool = True, normalize_obs: bool = False,
                 log_std_init: float = 0.0, gsde: bool = False):
        super().__init__()
        if (n_actions is None) == (act_dim is None):
            raise ConfigError("give exactly one of n_actions (discrete) or act_dim (continuous)")
        self.obs_dim, self.n_actions, self.act_dim = int(obs_dim), n_actions, act_dim
        self.hidden = check_hidden("hidden", hidden)
        self.orthogonal_init, self.normalize_obs = orthogonal_init, normalize_obs
        self.log_std_init = float(log_std_init)
        self.continuous = act_dim is not None
        if gsde and not self.continuous:
            raise ConfigError("gsde needs continuous actions (act_dim), not n_actions")
        self.gsde = bool(gsde)
        self.exploration: torch.Tensor | None = None  # gSDE: unit-normal draws, (N, latent, act_dim)
        out = act_dim if self.continuous else n_actions
        self.actor = mlp([self.obs_dim, *self.hidden, out])
        self.critic = mlp([self.obs_dim, *self.hidden, 1])
        if self.continuous:
            shape = (self.hidden[-1], act_dim) if self.gsde else (act_dim,)
            self.log_std = nn.Parameter(torch.full(shape, self.log_std_init))
        if orthogonal_init:
            orthogonal_(self.actor, np.sqrt(2))
            orthogonal_(self.critic, np.sqrt(2))
            orthogonal_(self.actor[-1], 0.01)
            orthogonal_(self.critic[-1], 1.0)
        self.obs_norm = ObsNormalizer(self.obs_dim) if normalize_obs else None

    @property
    def kwargs(self) -> dict:
        """The constructor arguments, enough to rebuild the network from a checkpoint."""
        return {"obs_dim": self.obs_dim, "n_actions": self.n_actions, "act_dim": self.act_dim,
                "hidden": list(self.hidden), "orthogonal_init": self.orthogonal_init,
                "normalize_obs": self.normalize_obs, "log_std_init": self.log_std_init, "gsde": self.gsde}

    def _features(self, obs: torch.Tensor) -> torch.Tensor:
        return self.obs_norm(obs) if self.obs_norm is not None else obs

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.critic(self._features(obs)).squeeze(-1)

    def dist(self, obs: torch.Tensor) -> torch.distributions.Distribution:
        if self.gsde:
            latent = self.actor[:-1](self._features(obs))
            return torch.distributions.Normal(self.actor[-1](latent), gsde_std(latent.detach(), self.log_std))
        out = self.actor(self._features(obs))
        if self.continuous:
            return torch.distributions.Normal(out, self.log_std.exp().expand_as(out))
        return torch.distributions.Categorical(logits=out)

    def log_prob(self, dist: torch.distributions.Distribution, actions: torch.Tensor) -> torch.Tensor:
        if self.continuous:
            return dist.log_prob(actions).sum(-1)
        return dist.log_prob(actions.long())

    def entropy(self, dist: torch.distributions.Distribution) -> torch.Tensor:
        return dist.entropy().sum(-1) if self.continuous else dist.entropy()

    @torch.no_grad()
    def sample(self, obs: np.ndarray, generator: torch.Generator | None = None) -> np.ndarray:
        """Sample actions for a batch of observations ``(B, obs_dim)``: ``(B,)`` ints or ``(B, act_dim)`` floats."""
        obs_t = torch.as_tensor(obs, dtype=torch.float32)
        if self.gsde:
            latent = self.actor[:-1](self._features(obs_t))
            if self.exploration is None or len(self.exploration) != len(latent):
                self.reset_noise(len(latent), generator)
            return (self.actor[-1](latent) + gsde_noise(latent, self.log_std, self.exploration)).numpy()
        out = self.actor(self._features(obs_t))
        if self.continuous:
            noise = torch.randn(out.shape, generator=generator)
            return (out + self.log_std.exp() * noise).numpy()
        gumbel = -torch.log(-torch.log(torch.rand(out.shape, generator=generator).clamp_min(1e-12)))
        return (out + gumbel).argmax(-1).numpy()  # the Gumbel-max trick: a draw from softmax(out)

    def reset_noise(self, num_envs: int, generator: torch.Generator | None = None) -> None:
        r"""gSDE: draw a new noise matrix for each of ``num_envs`` envs (kept by :meth:`sample` until the next
        call; the unit-normal draws are kept and scaled by the current :math:`\sigma` at each step)."""
        if not self.gsde:
            raise ConfigError("reset_noise is for gSDE agents (gsde=True)")
        self.exploration = torch.randn((num_envs, *self.log_std.shape), generator=generator)

    def numpy_actor(self) -> NumpyActor:
        """A NumPy snapshot of the actor (with the observation normalization) for fast evaluation."""
        return NumpyActor(self.actor, self.obs_norm, continuous=self.continuous)

    @torch.no_grad()
    def mode(self, obs: np.ndarray) -> np.ndarray:
        """The distribution's mode: argmax for discrete actions, the mean for Gaussians."""
        out = self.actor(self._features(torch.as_tensor(obs, dtype=torch.float32)))
        return out.numpy() if self.continuous else out.argmax(-1).numpy()


GSDE_EPS = 1e-6
"""Added to the gSDE variance, as in Stable-Baselines3, so that a zero feature vector keeps a valid Gaussian."""


def gsde_std(latent: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    r"""Per-action standard deviation of gSDE, :math:`\sqrt{\sum_j z_j^2 \sigma_{jk}^2 + \epsilon}`.

    ``latent`` :math:`z`: ``(B, latent)``; ``log_std`` :math:`\log\sigma`: ``(latent, act_dim)``;
    returns ``(B, act_dim)``. By hand, :math:`z = (1, 2)` and :math:`\sigma = (1, 0.5)^\top`:
    :math:`1 \cdot 1 + 4 \cdot 0.25 = 2`, a standard deviation of :math:`\sqrt 2`.

    >>> log_std = torch.log(torch.tensor([[1.0], [0.5]]))
    >>> gsde_std(torch.tensor([[1.0, 2.0]]), log_std) ** 2
    tensor([[2.0000]])
    """
    return torch.sqrt(latent**2 @ torch.exp(2 * log_std) + GSDE_EPS)


def gsde_noise(latent: torch.Tensor, log_std: torch.Tensor, exploration: torch.Tensor) -> torch.Tensor:
    r"""gSDE's exploration noise :math:`z(s)^\top \Theta` with :math:`\Theta = \sigma \odot E`.

    ``latent`` ``(N, latent)``, one row per env; ``log_std`` ``(latent, act_dim)``; ``exploration``
    :math:`E` ``(N, latent, act_dim)``, unit-normal draws per env; returns ``(N, act_dim)``. With
    :math:`E` fixed the noise is a linear function of the features, so it changes smoothly from one
    state to the next; over draws of :math:`E` it is :math:`\mathcal{N}(0, \sum_j z_j^2 \sigma_{jk}^2)`
    (:func:`gsde_std`).

    >>> gsde_noise(torch.tensor([[1.0, 2.0]]), torch.zeros(2, 1),
    ...            torch.tensor([[[0.5], [-1.0]]]))
    tensor([[-1.5000]])
    """
    return torch.einsum("nl,nla->na", latent, log_std.exp() * exploration)


class QNetwork(nn.Module):
    r"""Action values :math:`Q_\theta(s, \cdot)` for ``n`` discrete actions: an MLP with ReLU between its layers.

    ==================  ===================================  ====================================
    call                shapes                               meaning
    ==================  ===================================  ====================================
    ``q_net(obs)``      ``(B, obs_dim) -> (B, n_actions)``   :math:`Q_\theta(s, a)` for every action
    ``mode(obs)``       ``(B, obs_dim) -> (B,)`` ints        the greedy action :math:`\arg\max_a Q_\theta(s, a)`
    ==================  ===================================  ====================================

    Args:
        obs_dim: size of the observation vector.
        n_actions: number of discrete actions.
        hidden: sizes of the hidden layers.

    >>> q_net = QNetwork(obs_dim=4, n_actions=2)
    >>> q_net(torch.zeros(3, 4)).shape, q_net.mode(np.zeros((3, 4))).shape
    (torch.Size([3, 2]), (3,))
    """

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int] = (64, 64)):
        super().__init__()
        self.obs_dim, self.n_actions, self.hidden = int(obs_dim), int(n_actions), check_hidden("hidden", hidden)
        self.net = mlp([self.obs_dim, *self.hidden, self.n_actions], activation=nn.ReLU)

    def __repr__(self) -> str:
        return f"QNetwork(obs_dim={self.obs_dim}, n_actions={self.n_actions}, hidden={self.hidden})"

    @property
    def kwargs(self) -> dict:
        """The constructor arguments, enough to rebuild the network from a checkpoint."""
        return {"obs_dim": self.obs_dim, "n_actions": self.n_actions, "hidden": list(self.hidden)}

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)

    @torch.no_grad()
    def mode(self, obs: np.ndarray) -> np.ndarray:
        """The greedy action for each observation of a batch ``(B, obs_dim)``; returns ``(B,)`` ints."""
        return self(torch.as_tensor(obs, dtype=torch.float32)).argmax(-1).numpy()

    def numpy_actor(self) -> NumpyActor:
        """A NumPy snapshot of the network (``logits`` are the action values) for acting fast; take a new one
        after each update."""
        return NumpyActor(self.net)


class NumpyTanhActor(NumpyActor):
    r"""A NumPy snapshot of a continuous actor whose actions are squashed into the bounds by a tanh:
    :math:`a = c + h \tanh(u)`, with :math:`c` the middle of the action box and :math:`h` its half-range.

    The network's first ``act_dim`` outputs are the pre-tanh mean :math:`\mu(s)`; a Gaussian actor's next
    ``act_dim`` are :math:`\log\sigma(s)` (clipped to ``log_std_bounds``), which :meth:`sample` draws with.
    """

    def __init__(self, net: nn.Sequential, center: np.ndarray, half_range: np.ndarray,
                 log_std_bounds: tuple[float, float] | None = None):
        super().__init__(net, continuous=True)
        self.center = np.asarray(center, dtype=np.float32)
        self.half_range = np.asarray(half_range, dtype=np.float32)
        self.act_dim, self.log_std_bounds = len(self.center), log_std_bounds

    def mode(self, obs: np.ndarray) -> np.ndarray:
        r"""The deterministic action :math:`c + h\tanh(\mu(s))`, ``(act_dim,)`` or ``(B, act_dim)``."""
        return self.center + self.half_range * np.tanh(self.logits(obs)[..., :self.act_dim])

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        r"""A squashed Gaussian draw :math:`c + h\tanh(\mu + \sigma\varepsilon)`, :math:`\varepsilon \sim
        \mathcal N(0, I)`, for a batch ``(B, obs_dim)``; returns ``(B, act_dim)`` (a Gaussian actor only)."""
        if self.log_std_bounds is None:
            raise TypeError("a deterministic actor has no distribution to sample; add exploration noise to mode()")
        out = self.logits(obs)
        mean, log_std = out[..., :self.act_dim], np.clip(out[..., self.act_dim:], *self.log_std_bounds)
        u = mean + np.exp(log_std) * rng.standard_normal(mean.shape).astype(np.float32)
        return self.center + self.half_range * np.tanh(u)


class BoundedActor(nn.Module):
    """What the two continuous actors share: an observation-to-``outputs`` ReLU MLP, the action bounds as
    buffers (``center``, ``half_range``, saved in checkpoints), the constructor arguments, and acting."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int], low, high, outputs: int):
        super().__init__()
        self.obs_dim, self.act_dim, self.hidden = int(obs_dim), int(act_dim), check_hidden("hidden", hidden)
        low = np.broadcast_to(np.asarray(low, dtype=np.float32), (self.act_dim,))
        high = np.broadcast_to(np.asarray(high, dtype=np.float32), (self.act_dim,))
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low < high)):
            raise ConfigError(f"action bounds must be finite with low < high, got low={low.tolist()}, "
                              f"high={high.tolist()}")
        self.low, self.high = low.tolist(), high.tolist()
        self.register_buffer("center", torch.as_tensor((high + low) / 2))
        self.register_buffer("half_range", torch.as_tensor((high - low) / 2))
        self.net = mlp([self.obs_dim, *self.hidden, outputs * self.act_dim], activation=nn.ReLU)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(obs_dim={self.obs_dim}, act_dim={self.act_dim}, hidden={self.hidden}, "
                f"low={self.low}, high={self.high})")

    @property
    def kwargs(self) -> dict:
        """The constructor arguments, enough to rebuild the network from a checkpoint."""
        return {"obs_dim": self.obs_dim, "act_dim": self.act_dim, "hidden": list(self.hidden), "low": self.low,
                "high": self.high}

    def numpy_actor(self) -> NumpyTanhActor:
        """A NumPy snapshot for acting fast (:class:`NumpyTanhActor`); take a new one after each update."""
        return NumpyTanhActor(self.net, self.center.numpy(), self.half_range.numpy(),
                              getattr(self, "log_std_bounds", None))

    @torch.no_grad()
    def mode(self, obs: np.ndarray) -> np.ndarray:
        r"""The deterministic action :math:`c + h\tanh(\mu_\phi(s))` for a batch ``(B, obs_dim)``; returns
        ``(B, act_dim)`` float32, within the bounds (what an evaluation plays)."""
        out = self.net(torch.as_tensor(obs, dtype=torch.float32))[..., :self.act_dim]
        return (self.center + self.half_range * torch.tanh(out)).numpy()


class DeterministicActor(BoundedActor):
    r"""A deterministic policy :math:`\mu_\phi(s) = c + h \tanh(f_\phi(s))` (DDPG, TD3), inside the action box
    :math:`[c - h, c + h]` = ``[low, high]``: an MLP with ReLU between its layers, and a tanh rescaled to the bounds.

    ==============  ======================================  ===================================
    call            shapes                                  meaning
    ==============  ======================================  ===================================
    ``actor(obs)``  ``(B, obs_dim) -> (B, act_dim)``        :math:`\mu_\phi(s)`, differentiable
    ``mode(obs)``   NumPy ``(B, obs_dim) -> (B, act_dim)``  the same, without gradient
    ==============  ======================================  ===================================

    Args:
        obs_dim: observation size.
        act_dim: action size.
        hidden: hidden layer sizes.
        low, high: the action bounds, floats or ``(act_dim,)`` sequences.

    >>> actor = DeterministicActor(3, 1, hidden=(8,), low=-2.0, high=2.0)
    >>> a = actor(torch.zeros(5, 3))
    >>> a.shape, bool(a.abs().max() <= 2), actor.mode(np.zeros((5, 3))).shape
    (torch.Size([5, 1]), True, (5, 1))
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (64, 64), low=-1.0, high=1.0):
        super().__init__(obs_dim, act_dim, hidden, low, high, outputs=1)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.center + self.half_range * torch.tanh(self.net(obs))


class SquashedGaussianActor(BoundedActor):
    r"""A tanh-squashed Gaussian policy (SAC): :math:`u \sim \mathcal N(\mu_\phi(s), \operatorname{diag}
    \sigma_\phi(s)^2)`, :math:`a = c + h \tanh(u)`, inside ``[low, high]`` = :math:`[c - h, c + h]`.

    One ReLU MLP outputs both :math:`\mu_\phi(s)` and :math:`\log\sigma_\phi(s)`, the latter clipped to
    :attr:`log_std_bounds`. Sampling with the reparameterization trick and the log-probability with its
    change-of-variables term live with the algorithm (:func:`rlcourse.sac.squashed_sample`,
    :func:`rlcourse.sac.squashed_log_prob`); the deterministic action is :math:`c + h\tanh(\mu_\phi(s))`.

    ==============  ================================================  ===============================================
    call            shapes                                            meaning
    ==============  ================================================  ===============================================
    ``actor(obs)``  ``(B, obs_dim) -> ((B, act_dim), (B, act_dim))``  :math:`\mu_\phi(s)`, :math:`\log\sigma_\phi(s)`
    ``mode(obs)``   NumPy ``(B, obs_dim) -> (B, act_dim)``            :math:`c + h\tanh(\mu_\phi(s))`
    ==============  ================================================  ===============================================

    >>> actor = SquashedGaussianActor(3, 2, hidden=(8,), low=[-1, 0], high=[1, 4])
    >>> mean, log_std = actor(torch.zeros(5, 3))
    >>> mean.shape, log_std.shape, actor.half_range.tolist()
    (torch.Size([5, 2]), torch.Size([5, 2]), [1.0, 2.0])
    """

    log_std_bounds = (-20.0, 2.0)
    r""":math:`\log\sigma` is clipped to this range (a very small or very large spread is numerically unsafe)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (64, 64), low=-1.0, high=1.0):
        super().__init__(obs_dim, act_dim, hidden, low, high, outputs=2)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = self.net(obs).chunk(2, dim=-1)
        return mean, log_std.clamp(*self.log_std_bounds)


class QCritics(nn.Module):
    r"""``critics`` action-value networks :math:`Q_{\theta_1}(s, a), \dots, Q_{\theta_k}(s, a)` for continuous
    actions, computed in one batched pass: each layer's weights are stacked, ``(k, n_in, n_out)``, so the
    :math:`k` MLPs (ReLU between the layers) cost one batched matrix product per layer instead of :math:`k`.
    The critics share no weight and start from independent initializations (PyTorch's ``Linear`` default).
    DDPG uses one critic; TD3 and SAC two (clipped double Q).

    =========================  ========================================  ==========================
    call                       shapes                                    meaning
    =========================  ========================================  ==========================
    ``critics(obs, actions)``  ``(B, obs_dim), (B, act_dim) -> (k, B)``  :math:`Q_{\theta_i}(s, a)`
    =========================  ========================================  ==========================

    >>> critics = QCritics(obs_dim=3, act_dim=1, hidden=(8, 8))
    >>> critics(torch.zeros(5, 3), torch.zeros(5, 1)).shape
    torch.Size([2, 5])
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (64, 64), critics: int = 2):
        super().__init__()
        self.obs_dim, self.act_dim, self.hidden = int(obs_dim), int(act_dim), check_hidden("hidden", hidden)
        self.critics = int(critics)
        sizes = [self.obs_dim + self.act_dim, *self.hidden, 1]
        self.weights, self.biases = nn.ParameterList(), nn.ParameterList()
        for n_in, n_out in zip(sizes[:-1], sizes[1:]):
            bound = 1 / np.sqrt(n_in)  # nn.Linear's default initialization, drawn for each critic
            self.weights.append(nn.Parameter(torch.empty(self.critics, n_in, n_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(self.critics, 1, n_out).uniform_(-bound, bound)))

    def __repr__(self) -> str:
        return (f"QCritics(obs_dim={self.obs_dim}, act_dim={self.act_dim}, hidden={self.hidden}, "
                f"critics={self.critics})")

    @property
    def kwargs(self) -> dict:
        """The constructor arguments, enough to rebuild the networks from a checkpoint."""
        return {"obs_dim": self.obs_dim, "act_dim": self.act_dim, "hidden": list(self.hidden),
                "critics": self.critics}

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        x = torch.cat([obs, actions], dim=-1).expand(self.critics, -1, -1)  # (k, B, obs_dim + act_dim)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = torch.baddbmm(b, x, w)  # (k, B, n_out)
            if i < last:
                x = torch.relu(x)
        return x.squeeze(-1)


#: The smallest positive float32 (about 1.4e-45, a denormal), made from its bits so that no conversion can flush it.
_TINY = np.array([1], dtype=np.int32).view(np.float32)[0]


def _flushing() -> bool:
    """Whether this thread's CPU arithmetic now flushes denormal floats to zero (torch has no getter for it).

    The mode is a flag of the CPU thread, shared by torch and NumPy, so the product of
    a denormal and 1 shows it: zero when flushing is on. A NumPy scalar product costs
    about 0.1 µs, a torch one about 4 µs.
    """
    return _TINY * np.float32(1.0) == 0.0


@contextmanager
def denormals_flushed() -> Iterator[None]:
    """Treat denormal floats (below about 1.2e-38) as zero in this thread's CPU arithmetic, inside a ``with`` block.

    Under weight decay, the weights into a ReLU channel that never fires shrink
    towards zero until they are denormal, and x86 CPUs compute with denormals tens
    of times slower: a Connect Four network's forward pass went from 2.6 ms to 67 ms
    after a few iterations of training. Flushing them changes no result that matters
    (they are smaller than any weight that has an effect).

    On leaving the block, the thread's mode is restored to what it was before: a call
    that flushes inside leaves nothing changed for the code that runs after it (a PPO
    run later in the same process is bit-identical to one in a fresh process). Blocks
    nest. On a CPU that cannot flush, the block changes nothing.

    >>> # about 1.4e-45, a denormal
    >>> tiny = torch.tensor([1], dtype=torch.int32).view(torch.float32)
    >>> with denormals_flushed():
    ...     (tiny * 1.0).item()
    0.0
    >>> (tiny * 1.0).item() > 0  # restored: kept, the CPU's default
    True
    """
    if _flushing():  # already on (an enclosing block, or the caller's choice): leave it as it is
        yield
        return
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


class ResidualBlock(nn.Module):
    r"""Two 3x3 convolutions with batch normalization and a skip connection, ``(B, C, H, W)`` to the same:
    :math:`h \mapsto \mathrm{relu}(h + \mathrm{BN}(W_2 * \mathrm{relu}(\mathrm{BN}(W_1 * h))))`."""

    def __init__(self, channels: int):
        super().__init__()
        self.body = nn.Sequential(nn.Conv2d(channels, channels, 3, padding=1, bias=False), nn.BatchNorm2d(channels),
                                  nn.ReLU(), nn.Conv2d(channels, channels, 3, padding=1, bias=False),
                                  nn.BatchNorm2d(channels))

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        return torch.relu(h + self.body(h))


class PolicyValueNet(nn.Module):
    r"""AlphaZero's network: one convolutional trunk, a policy head and a value head.

    Input: the game's canonical planes ``(B, 2, rows, cols)`` (the mover's stones,
    the opponent's). Output: policy logits ``(B, n_actions)`` over moves and a value
    :math:`v \in [-1, 1]`, ``(B,)``, the expected outcome for the player to move.

    The plain trunk (``residual=False``) is a 3x3 convolution and ``blocks`` more, each
    followed by a ReLU. The residual trunk (``residual=True``, AlphaZero's own; He et al.,
    2016) is a 3x3 convolution with batch normalization, then ``blocks`` residual blocks,
    each :math:`h \mapsto \mathrm{relu}(h + \mathrm{BN}(W_2 * \mathrm{relu}(\mathrm{BN}(W_1 * h))))`:
    two convolutions per block, so ``blocks=2`` costs about what the plain ``blocks=4`` does.

    >>> net = PolicyValueNet(rows=6, cols=7, n_actions=7, channels=8, blocks=1)
    >>> logits, value = net(torch.zeros(3, 2, 6, 7))
    >>> logits.shape, value.shape
    (torch.Size([3, 7]), torch.Size([3]))
    >>> deep = PolicyValueNet(rows=6, cols=7, n_actions=7, channels=8, blocks=2,
    ...                       residual=True)
    >>> convs = [m for m in deep.trunk.modules() if isinstance(m, nn.Conv2d)]
    >>> len(convs)  # the first, and two per block
    5
    """

    def __init__(self, rows: int, cols: int, n_actions: int, channels: int = 64, blocks: int = 3,
                 residual: bool = False):
        super().__init__()
        rows, cols, n_actions, channels = (check_positive(name, value) for name, value in
                                           (("rows", rows), ("cols", cols), ("n_actions", n_actions),
                                            ("channels", channels)))
        blocks = check_non_negative("blocks", blocks)
        residual = check_flag("residual", residual)
        if blocks > MAX_LAYERS:
            raise ConfigError(f"blocks must be at most {MAX_LAYERS}, got {blocks}")
        cells = rows * cols
        convs = blocks * (2 if residual else 1)
        check_network_memory((2 * 9 + 1) * channels + convs * (9 * channels + 1) * channels
                             + 2 * ((channels + 1) * 2) + (2 * cells + 1) * (n_actions + 64) + 65,
                             "use fewer channels or blocks")
        self.rows, self.cols, self.n_actions, self.channels, self.blocks = rows, cols, n_actions, channels, blocks
        self.residual = residual
        if residual:
            self.trunk = nn.Sequential(nn.Conv2d(2, channels, 3, padding=1, bias=False), nn.BatchNorm2d(channels),
                                       nn.ReLU(), *(ResidualBlock(channels) for _ in range(blocks)))
        else:
            layers: list[nn.Module] = [nn.Conv2d(2, channels, 3, padding=1), nn.ReLU()]
            for _ in range(blocks):
                layers += [nn.Conv2d(channels, channels, 3, padding=1), nn.ReLU()]
            self.trunk = nn.Sequential(*layers)
        # The heads start with a linear 1x1 bottleneck: a ReLU on so few channels can die for every input,
        # which freezes the head at a constant (it happened to a value head here).
        self.policy_head = nn.Sequential(nn.Conv2d(channels, 2, 1), nn.Flatten(), nn.Linear(2 * rows * cols, n_actions))
        self.value_head = nn.Sequential(nn.Conv2d(channels, 2, 1), nn.Flatten(), nn.Linear(2 * rows * cols, 64),
                                        nn.ReLU(), nn.Linear(64, 1), nn.Tanh())

    @property
    def kwargs(self) -> dict:
        kwargs = {"rows": self.rows, "cols": self.cols, "n_actions": self.n_actions, "channels": self.channels,
                  "blocks": self.blocks}
        if self.residual:  # only when on, so that the records of plain networks read as they always have
            kwargs["residual"] = True
        return kwargs

    def forward(self, planes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.trunk(planes)
        return self.policy_head(h), self.value_head(h).squeeze(-1)

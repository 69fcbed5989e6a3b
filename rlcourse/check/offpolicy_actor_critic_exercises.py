r"""Checkers for the exercises of ``book/offpolicy_actor_critic.md``: the tanh-squashed log-probability, TD3's
clipped double-Q target with target-policy smoothing, and SAC's soft target."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from rlcourse.check._grading import Case, Verdict, _grade

__all__ = ["squashed_log_prob", "td3_target", "soft_q_target"]


def _tensor(values, dtype=None):
    import torch

    return torch.tensor(np.array(values, dtype=float), dtype=dtype or torch.float64)


def _log1m_tanh_sq(u):
    r""":math:`\log(1 - \tanh^2 u) = 2(\log 2 - u - \operatorname{softplus}(-2u))`, finite for every ``u``."""
    import torch.nn.functional as F

    return 2 * (math.log(2) - u - F.softplus(-2 * u))


def _gaussian_log_prob(x, mean, log_std):
    return -0.5 * ((x - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)


# --- the tanh-squashed log-probability ---


def _squash_cases(rng: np.random.Generator) -> list[Case]:
    def case(name, u, mean, log_std, scale):
        u = np.atleast_2d(np.asarray(u, float))
        return Case(name, dict(u=_tensor(u), mean=_tensor(np.broadcast_to(mean, u.shape)),
                               log_std=_tensor(np.broadcast_to(log_std, u.shape)), scale=_tensor(scale)), u.size)

    cases = [case("hand-worked: u = 0, mean 0, std 1, scale 1: tanh is flat at 0, the density is the Gaussian's "
                  "(answer -0.9189)", [[0.0]], 0.0, 0.0, [1.0]),
             case("hand-worked: u = 0, mean 0, std 1, scale 2: the action is spread over twice the range "
                  "(answer -0.9189 - log 2 = -1.6121)", [[0.0]], 0.0, 0.0, [2.0]),
             case("hand-worked: u = 1, mean 0, std 1, scale 1 (answer -1.4189 - log(1 - tanh(1)^2) = -0.5514)",
                  [[1.0]], 0.0, 0.0, [1.0]),
             case("a saturated action: u = 20, tanh(u) rounds to 1 (answer 37.19: a density far above 1, from the stable form)",
                  [[20.0]], 19.0, 0.0, [1.0]),
             case("two dimensions, the log-probability is their sum", [[0.5, -1.0]], [0.2, -0.5], [-0.5, 0.3],
                  [1.0, 1.0]),
             case("two dimensions with scales 2 and 0.5", [[0.3, 1.5], [-2.0, 0.1]], [[0.0, 1.0], [-1.0, 0.0]],
                  [[0.0, -1.0], [0.5, -0.2]], [2.0, 0.5])]
    for i in range(5):
        batch, dims = int(rng.integers(2, 12)), int(rng.integers(1, 4))
        mean = rng.normal(size=(batch, dims)).round(3)
        log_std = rng.uniform(-2, 1, size=(batch, dims)).round(3)
        u = (mean + np.exp(log_std) * rng.normal(size=(batch, dims))).round(4)
        scale = rng.uniform(0.5, 3, size=dims).round(2)
        cases.append(case(f"random batch {i + 1} ({batch} samples, {dims} dimensions)", u, mean, log_std, scale))
    return cases


def squashed_log_prob(fn: Callable, verbose: bool = True) -> Verdict:
    r"""Check ``fn(u, mean, log_std, scale) -> log_prob``: the log-density of the squashed action
    :math:`a = c \odot \tanh(u)`, :math:`u \sim \mathcal N(\mu, \operatorname{diag}\sigma^2)`,

    .. math::
        \log \pi(a \mid s) = \sum_i \Big[\log \mathcal N(u_i; \mu_i, \sigma_i) - \log\big(1 - \tanh^2 u_i\big)
        - \log c_i\Big],

    with ``u``, ``mean`` and ``log_std`` :math:`\log\sigma` of shape ``(B, act_dim)``, ``scale`` :math:`c` the
    action's half-range ``(act_dim,)``, and the result ``(B,)`` (see :func:`rlcourse.sac.squashed_log_prob`).
    The cases are float64 tensors; a saturated case (``u = 20``) needs a form of :math:`\log(1 - \tanh^2 u)` that
    stays finite there.
    """
    from rlcourse import sac

    def reference(u, mean, log_std, scale):
        return sac.squashed_log_prob(u, mean, log_std, scale=scale)

    def with_correction(correction, gauss_at=None, scale_sign=-1.0):
        def wrong(u, mean, log_std, scale):
            x = u if gauss_at is None else gauss_at(u)
            out = (_gaussian_log_prob(x, mean, log_std) - correction(u)).sum(-1)
            return out + scale_sign * scale.log().sum()
        return wrong

    import torch

    mistakes = {
        "no-change-of-variables": (with_correction(lambda u: 0 * u),
                                   "that is the Gaussian's density of u, not of a = tanh(u): subtract the change "
                                   "of variables, log(1 - tanh(u)^2), in every dimension."),
        "correction-sign": (with_correction(lambda u: -_log1m_tanh_sq(u)),
                            "the change of variables has the wrong sign: tanh squeezes the density's mass together, "
                            "so log pi(a) = log N(u) - log(1 - tanh(u)^2), a minus."),
        "tanh-twice": (with_correction(lambda u: _log1m_tanh_sq(torch.tanh(u))),
                       "tanh is applied twice: the correction is log(1 - tanh(u)^2) of the pre-tanh sample u, not of "
                       "the action tanh(u)."),
        "gaussian-at-the-action": (with_correction(_log1m_tanh_sq, gauss_at=torch.tanh),
                                   "the Gaussian's density is that of the pre-tanh sample u, N(u; mean, std), not of "
                                   "the squashed action tanh(u)."),
        "no-scale-term": (with_correction(_log1m_tanh_sq, scale_sign=0.0),
                          "the action is scale * tanh(u): spreading it over a wider range divides its density by "
                          "the scale, so subtract sum_i log(scale_i) too."),
        "scale-sign": (with_correction(_log1m_tanh_sq, scale_sign=1.0),
                       "the log-scale term has the wrong sign: a wider action range means a lower density, "
                       "so subtract sum_i log(scale_i)."),
        "epsilon-in-log": (with_correction(lambda u: torch.log(1 - torch.tanh(u) ** 2 + 1e-6)),
                           "log(1 - tanh(u)^2 + 1e-6) is biased wherever tanh(u) nears +-1 (by up to 14 nats per "
                           "dimension): use the exact, stable form 2 * (log 2 - u - softplus(-2u))."),
    }
    verdict = _grade("squashed_log_prob", fn, _squash_cases(np.random.default_rng(24)), reference, mistakes,
                     "log_prob = (Normal(mean, log_std.exp()).log_prob(u) - 2 * (log 2 - u - softplus(-2u)))"
                     ".sum(-1) - scale.log().sum()", verbose=False)
    failure = verdict.failure
    if failure is not None and failure.mistake is None and not isinstance(failure.actual, str) and \
            not np.all(np.isfinite(np.asarray(failure.actual, dtype=float))):
        failure.mistake = "unstable"
        failure.hint = ("your output is infinite or NaN where tanh(u) rounds to +-1: log(1 - tanh(u)^2) is log 0 "
                        "there; write it as 2 * (log 2 - u - softplus(-2u)), which is exact and finite.")
    if verbose:
        print(verdict)
    return verdict


# --- TD3's target: clipped double Q with target-policy smoothing ---


class _Critic:
    r"""A target critic with a closed form, :math:`Q(s, a) = c + w^\top s - k \lVert a - m\rVert^2`: the cases
    need one that depends on the action, so that where the action lands matters."""

    def __init__(self, c, w, k, m):
        self.c, self.w, self.k, self.m = float(c), np.asarray(w, float), float(k), np.asarray(m, float)

    def __call__(self, obs, act):
        import torch

        w, m = torch.as_tensor(self.w, dtype=obs.dtype), torch.as_tensor(self.m, dtype=act.dtype)
        return self.c + obs @ w - self.k * ((act - m) ** 2).sum(-1)

    def __repr__(self):
        return (f"Q(s, a) = {self.c:g} + {np.round(self.w, 3).tolist()} . s - {self.k:g} * "
                f"||a - {np.round(self.m, 3).tolist()}||^2")


def _td3_cases(rng: np.random.Generator) -> list[Case]:
    f, t = False, True

    def case(name, rewards, next_obs, next_action, noise, terminated, truncated, gamma, q1, q2, noise_clip, low,
             high):
        inputs = dict(rewards=_tensor(rewards), next_obs=_tensor(np.atleast_2d(next_obs)),
                      next_action=_tensor(np.atleast_2d(next_action)), noise=_tensor(np.atleast_2d(noise)),
                      terminated=_tensor(terminated).bool(), truncated=_tensor(truncated).bool(), gamma=gamma,
                      q1=q1, q2=q2, noise_clip=noise_clip, low=_tensor(low), high=_tensor(high))
        return Case(name, inputs, len(rewards))

    flat1, flat2 = _Critic(3.0, [0.0], 0.0, [0.0]), _Critic(5.0, [0.0], 0.0, [0.0])
    bowl1, bowl2 = _Critic(0.0, [1.0], 1.0, [0.0]), _Critic(1.0, [0.5], 2.0, [0.5])
    cases = [case("hand-worked: critics 3 and 5 whatever the action, r = 1, gamma 0.5: the smaller, 3 "
                  "(answer 1 + 0.5 * 3 = 2.5)", [1.0], [[0.0]], [[0.0]], [[0.0]], [f], [f], 0.5, flat1, flat2,
                  0.5, [-1.0], [1.0]),
             case("a normal step, a termination and a truncation (answer 2.5, 1, 2.5)", [1.0] * 3, [[0.0]] * 3,
                  [[0.0]] * 3, [[0.0]] * 3, [f, t, f], [f, f, t], 0.5, flat1, flat2, 0.5, [-1.0], [1.0]),
             case("hand-worked: noise 2 is clipped to 0.5, so a' = 0.5; Q1 = -0.25, Q2 = 1 (answer 0 + 1 * -0.25)",
                  [0.0], [[0.0]], [[0.0]], [[2.0]], [f], [f], 1.0, bowl1, bowl2, 0.5, [-1.0], [1.0]),
             case("hand-worked: a = 0.9 plus noise 0.4 is 1.3, clipped to the bound 1 (answer -1)", [0.0], [[0.0]],
                  [[0.9]], [[0.4]], [f], [f], 1.0, bowl1, bowl2, 0.5, [-1.0], [1.0]),
             case("the smaller critic changes from one transition to the next", [0.0, 0.0, 0.0],
                  [[0.0], [2.0], [-1.0]], [[0.2], [-0.5], [0.8]], [[0.1], [-0.3], [0.2]], [f, f, f], [f, f, f], 0.9,
                  bowl1, bowl2, 0.5, [-1.0], [1.0]),
             case("Pendulum's torque in [-2, 2], noise beyond the clip both ways", [-1.0, -2.0],
                  [[0.5, 0.5, 0.1], [-0.2, 1.0, 0.0]], [[1.8], [-1.9]], [[0.9], [-0.8]], [f, f], [t, f], 0.99,
                  _Critic(-1.0, [0.2, -0.1, 0.0], 0.5, [1.0]), _Critic(-0.5, [0.0, 0.3, 0.1], 0.3, [-1.0]), 0.5,
                  [-2.0], [2.0])]
    for i in range(5):
        batch, obs_dim, act_dim = int(rng.integers(3, 16)), int(rng.integers(1, 4)), int(rng.integers(1, 3))
        high = rng.uniform(0.5, 2.5, size=act_dim).round(2)
        critics = [_Critic(round(rng.normal(), 2), rng.normal(size=obs_dim).round(2), round(rng.uniform(0.2, 2), 2),
                           rng.uniform(-1, 1, size=act_dim).round(2)) for _ in range(2)]
        terminated = rng.random(batch) < 0.2
        truncated = ~terminated & (rng.random(batch) < 0.2)
        cases.append(case(f"random batch {i + 1} ({batch} transitions, {act_dim}-dimensional actions)",
                          rng.normal(size=batch).round(3), rng.normal(size=(batch, obs_dim)).round(3),
                          (rng.uniform(-1, 1, size=(batch, act_dim)) * high).round(3),
                          (0.4 * rng.normal(size=(batch, act_dim))).round(3), terminated, truncated,
                          float(rng.uniform(0.8, 1.0)), *critics, 0.5, -high, high))
    return cases


def td3_target(fn: Callable, verbose: bool = True) -> Verdict:
    r"""Check ``fn(rewards, next_obs, next_action, noise, terminated, truncated, gamma, q1, q2, noise_clip, low,
    high) -> targets``: TD3's target with target-policy smoothing and clipped double Q,

    .. math::
        \tilde a' = \operatorname{clip}\big(\mu_{\bar\phi}(s') + \operatorname{clip}(\epsilon, -c, c),\,
        a_\text{low}, a_\text{high}\big), \qquad
        y = r + \gamma (1 - d^\text{term}) \min_{k=1,2} Q_{\bar\theta_k}(s', \tilde a').

    ``next_action`` :math:`\mu_{\bar\phi}(s')` and ``noise`` :math:`\epsilon` are ``(B, act_dim)``, ``next_obs``
    ``(B, obs_dim)``, ``rewards`` and the two masks ``(B,)``, ``low`` and ``high`` ``(act_dim,)``; ``q1`` and
    ``q2`` are the target critics, ``q(obs, act) -> (B,)``. A truncation bootstraps (see
    :func:`rlcourse.td3.smoothed_target_action` and :func:`rlcourse.td3.clipped_double_q_target`).
    """
    import torch

    from rlcourse import td3

    def target(rewards, next_obs, a, terminated, gamma, q1, q2, combine=torch.minimum):
        return rewards + gamma * (~terminated).to(rewards.dtype) * combine(q1(next_obs, a), q2(next_obs, a))

    def reference(rewards, next_obs, next_action, noise, terminated, truncated, gamma, q1, q2, noise_clip, low,
                  high):
        a = td3.smoothed_target_action(next_action, noise, noise_clip, low, high)
        return td3.clipped_double_q_target(rewards, q1(next_obs, a), q2(next_obs, a), terminated, gamma)

    def wrong(action=None, combine=torch.minimum, mask=None, discount=True):
        def run(rewards, next_obs, next_action, noise, terminated, truncated, gamma, q1, q2, noise_clip, low, high):
            a = (td3.smoothed_target_action(next_action, noise, noise_clip, low, high) if action is None
                 else action(next_action, noise, noise_clip, low, high))
            done = terminated if mask is None else mask(terminated, truncated)
            return target(rewards, next_obs, a, done, gamma if discount else 1.0, q1, q2, combine)
        return run

    mistakes = {
        "max-not-min": (wrong(combine=torch.maximum),
                        "take the SMALLER of the two critics, min(Q1', Q2'): the max keeps the over-estimation "
                        "that clipped double Q is there to remove."),
        "mean-of-critics": (wrong(combine=lambda x, y: (x + y) / 2),
                            "the two critics are combined by their minimum, not their mean."),
        "one-critic": (wrong(combine=lambda x, y: x),
                       "only Q1' is used: the target takes min(Q1', Q2') at the smoothed action."),
        "noise-not-clipped": (wrong(action=lambda a, e, c, lo, hi: torch.maximum(torch.minimum(a + e, hi), lo)),
                              "clip the noise to [-noise_clip, noise_clip] before adding it, so that the smoothed "
                              "action stays near the target policy's."),
        "action-not-clipped": (wrong(action=lambda a, e, c, lo, hi: a + e.clamp(-c, c)),
                               "clip the smoothed action to the env's bounds [low, high]: the critics never saw "
                               "actions outside them."),
        "no-smoothing": (wrong(action=lambda a, e, c, lo, hi: a),
                         "the noise is missing: the critics are evaluated at mu'(s') + clip(noise, -c, c), clipped "
                         "to the bounds."),
        "truncation-as-termination": (wrong(mask=lambda term, trunc: term | trunc),
                                      "a truncation is not a termination: at a time limit the next state still has "
                                      "a future, so keep gamma * min Q'; only terminated zeroes it."),
        "mask-inverted": (wrong(mask=lambda term, trunc: ~term),
                          "the mask is inverted: multiply the bootstrap by (1 - terminated)."),
        "no-discount": (wrong(discount=False), "gamma is missing: y = r + gamma * (1 - terminated) * min Q'."),
    }
    return _grade("td3_target", fn, _td3_cases(np.random.default_rng(25)), reference, mistakes,
                  "a' = clip(next_action + clip(noise, -noise_clip, noise_clip), low, high); "
                  "y = rewards + gamma * (1 - terminated) * min(q1(next_obs, a'), q2(next_obs, a')).",
                  verbose=verbose)


# --- SAC's soft target ---


def _soft_cases(rng: np.random.Generator) -> list[Case]:
    f, t = False, True

    def case(name, rewards, q1, q2, log_prob, terminated, truncated, gamma, alpha):
        return Case(name, dict(rewards=_tensor(rewards), next_q1=_tensor(q1), next_q2=_tensor(q2),
                               next_log_prob=_tensor(log_prob), terminated=_tensor(terminated).bool(),
                               truncated=_tensor(truncated).bool(), gamma=gamma, alpha=alpha), len(rewards))

    cases = [case("hand-worked: Q' = 4 and 6, log pi(a'|s') = -2, alpha 0.5, gamma 0.5, r = 1: "
                  "1 + 0.5 * (4 - 0.5 * -2) (answer 3.5)", [1.0], [4.0], [6.0], [-2.0], [f], [f], 0.5, 0.5),
             case("a normal step, a termination and a truncation (answer 3.5, 1, 3.5)", [1.0] * 3, [4.0] * 3,
                  [6.0] * 3, [-2.0] * 3, [f, t, f], [f, f, t], 0.5, 0.5),
             case("alpha 0: the clipped double-Q target (answer 1 + 0.9 * 2 = 2.8)", [1.0], [3.0], [2.0], [1.5],
                  [f], [f], 0.9, 0.0),
             case("a positive log-probability (a narrow policy) lowers the target", [0.0, 0.0], [1.0, -1.0],
                  [2.0, -3.0], [1.0, 3.0], [f, f], [f, f], 0.99, 0.2)]
    for i in range(5):
        n = int(rng.integers(3, 20))
        terminated = rng.random(n) < 0.2
        truncated = ~terminated & (rng.random(n) < 0.2)
        cases.append(case(f"random batch {i + 1} ({n} transitions)", rng.normal(size=n).round(3),
                          (5 * rng.normal(size=n)).round(3), (5 * rng.normal(size=n)).round(3),
                          (2 * rng.normal(size=n)).round(3), terminated, truncated, float(rng.uniform(0.8, 1.0)),
                          float(rng.uniform(0.05, 1.0))))
    return cases


def soft_q_target(fn: Callable, verbose: bool = True) -> Verdict:
    r"""Check ``fn(rewards, next_q1, next_q2, next_log_prob, terminated, truncated, gamma, alpha) -> targets``: SAC's
    soft target, with :math:`a' \sim \pi(\cdot \mid s')` sampled from the current policy,

    .. math::
        y = r + \gamma (1 - d^\text{term}) \Big(\min_{k=1,2} Q_{\bar\theta_k}(s', a') - \alpha \log\pi(a' \mid s')\Big),

    every argument ``(B,)`` but ``gamma`` and ``alpha`` :math:`\alpha \ge 0`. A truncation bootstraps (see
    :func:`rlcourse.sac.soft_q_target`).
    """
    import torch

    from rlcourse import sac

    def reference(rewards, next_q1, next_q2, next_log_prob, terminated, truncated, gamma, alpha):
        return sac.soft_q_target(rewards, next_q1, next_q2, next_log_prob, terminated, gamma, alpha)

    def wrong(combine=torch.minimum, entropy=lambda lp, alpha: -alpha * lp, mask=None, outside=False):
        def run(rewards, next_q1, next_q2, next_log_prob, terminated, truncated, gamma, alpha):
            done = (terminated if mask is None else mask(terminated, truncated)).to(rewards.dtype)
            bonus = entropy(next_log_prob, alpha)
            if outside:
                return rewards + bonus + gamma * (1 - done) * combine(next_q1, next_q2)
            return rewards + gamma * (1 - done) * (combine(next_q1, next_q2) + bonus)
        return run

    mistakes = {
        "entropy-sign": (wrong(entropy=lambda lp, alpha: alpha * lp),
                         "the entropy term has the wrong sign: the bonus is the entropy, -log pi, so the target "
                         "subtracts alpha * log pi(a'|s')."),
        "no-alpha": (wrong(entropy=lambda lp, alpha: -lp),
                     "the entropy term is weighted by the temperature: - alpha * log pi(a'|s')."),
        "no-entropy": (wrong(entropy=lambda lp, alpha: 0 * lp),
                       "that is TD3's target: SAC's adds the next action's entropy bonus, - alpha * log pi(a'|s')."),
        "max-not-min": (wrong(combine=torch.maximum),
                        "take the smaller of the two critics, min(Q1', Q2'), as TD3 does."),
        "mean-of-critics": (wrong(combine=lambda x, y: (x + y) / 2),
                            "the two critics are combined by their minimum, not their mean."),
        "entropy-outside-the-bootstrap": (wrong(outside=True),
                                          "the entropy bonus is that of the NEXT state's action, part of V(s'): it is "
                                          "discounted and masked with Q', y = r + gamma * (1 - d) * (min Q' - alpha "
                                          "log pi)."),
        "truncation-as-termination": (wrong(mask=lambda term, trunc: term | trunc),
                                      "a truncation is not a termination: at a time limit the next state's soft "
                                      "value still counts; only terminated zeroes it."),
        "mask-inverted": (wrong(mask=lambda term, trunc: ~term),
                          "the mask is inverted: multiply the bootstrap by (1 - terminated)."),
    }
    return _grade("soft_q_target", fn, _soft_cases(np.random.default_rng(26)), reference, mistakes,
                  "y = rewards + gamma * (1 - terminated) * (min(next_q1, next_q2) - alpha * next_log_prob).",
                  verbose=verbose)

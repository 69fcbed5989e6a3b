"""The offpolicy_actor_critic chapter's graders: a learner's version passes, and each planted mistake is named.

The planted mistakes are written as a learner would write them (loops over the batch, math.tanh), not as the
graders' own models of them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from rlcourse import check


def grade(checker, fn):
    return checker(fn, verbose=False)


# --- the tanh-squashed log-probability ---


def squash_loop(u, mean, log_std, scale, correction=True, sign=1.0, twice=False, at_action=False, use_scale=True,
                scale_sign=1.0, epsilon=0.0, naive=False):
    """A learner's log pi(a|s), one sample and one dimension at a time, in plain floats."""
    out = []
    for b in range(u.shape[0]):
        total = 0.0
        for i in range(u.shape[1]):
            x, m, s = float(u[b, i]), float(mean[b, i]), math.exp(float(log_std[b, i]))
            y = math.tanh(x) if at_action else x
            total += -0.5 * ((y - m) / s) ** 2 - math.log(s) - 0.5 * math.log(2 * math.pi)
            if correction:
                z = math.tanh(math.tanh(x)) if twice else math.tanh(x)
                if naive:
                    jac = math.log(1 - z * z) if 1 - z * z > 0 else -math.inf
                elif epsilon:
                    jac = math.log(1 - z * z + epsilon)
                elif twice:
                    jac = math.log(1 - z * z)
                else:  # log(1 - tanh^2 x) = 2 (log 2 - x - softplus(-2x)), softplus written out stably
                    jac = 2 * (math.log(2) - x - (max(-2 * x, 0) + math.log1p(math.exp(-abs(2 * x)))))
                total -= sign * jac
            if use_scale:
                total -= scale_sign * math.log(float(scale[i]))
        out.append(total)
    return torch.tensor(out, dtype=torch.float64)


def test_squashed_log_prob_a_loop_and_torchs_transformed_distribution_pass():
    def with_torch(u, mean, log_std, scale):
        base = torch.distributions.Normal(mean, log_std.exp())
        squash = [torch.distributions.TanhTransform(), torch.distributions.AffineTransform(0.0, scale)]
        dist = torch.distributions.TransformedDistribution(base, squash)
        # TanhTransform's log|det| is computed stably; the action itself is rebuilt from u
        return dist.log_prob(scale * torch.tanh(u)).sum(-1) if u.abs().max() < 5 else squash_loop(u, mean, log_std,
                                                                                                    scale)

    assert grade(check.squashed_log_prob, squash_loop)
    verdict = grade(check.squashed_log_prob, with_torch)
    assert verdict and verdict.total >= 10


@pytest.mark.parametrize("kwargs, key", [
    (dict(correction=False), "no-change-of-variables"),
    (dict(sign=-1.0), "correction-sign"),
    (dict(twice=True), "tanh-twice"),
    (dict(at_action=True), "gaussian-at-the-action"),
    (dict(use_scale=False), "no-scale-term"),
    (dict(scale_sign=-1.0), "scale-sign"),
    (dict(epsilon=1e-6), "epsilon-in-log"),
    (dict(naive=True), "unstable"),
])
def test_squashed_log_prob_planted_mistakes(kwargs, key):
    verdict = grade(check.squashed_log_prob, lambda u, m, s, c: squash_loop(u, m, s, c, **kwargs))
    assert not verdict and verdict.failure.mistake == key, verdict


def test_squashed_log_prob_the_hand_worked_cases_are_what_their_names_say():
    one = torch.ones(1, 1, dtype=torch.float64)
    assert squash_loop(0 * one, 0 * one, 0 * one, [1.0]).item() == pytest.approx(-0.9189, abs=1e-4)
    assert squash_loop(0 * one, 0 * one, 0 * one, [2.0]).item() == pytest.approx(-1.6121, abs=1e-4)
    assert squash_loop(one, 0 * one, 0 * one, [1.0]).item() == pytest.approx(-0.5514, abs=1e-4)
    assert squash_loop(20 * one, 19 * one, 0 * one, [1.0]).item() == pytest.approx(37.19, abs=0.01)


def test_squashed_log_prob_a_per_dimension_answer_gets_the_shape_hint_and_errors_are_reported():
    def unsummed(u, mean, log_std, scale):
        return torch.distributions.Normal(mean, log_std.exp()).log_prob(u) - 2 * (
            math.log(2) - u - torch.nn.functional.softplus(-2 * u)) - scale.log()

    verdict = grade(check.squashed_log_prob, unsummed)
    assert not verdict and verdict.failure.mistake is None and "shape" in verdict.failure.hint

    def broken(u, mean, log_std, scale):
        raise RuntimeError("oops")

    verdict = grade(check.squashed_log_prob, broken)
    assert not verdict and "RuntimeError: oops" in verdict.failure.hint
    with pytest.raises(TypeError, match="check.squashed_log_prob"):
        check.squashed_log_prob("not a function")


# --- TD3's target ---


def td3_loop(rewards, next_obs, next_action, noise, terminated, truncated, gamma, q1, q2, noise_clip, low, high,
             combine=min, clip_noise=True, clip_action=True, smooth=True, merge_truncation=False, discount=True):
    """A learner's TD3 target, one transition at a time."""
    out = []
    for b in range(len(rewards)):
        a = next_action[b].clone()
        if smooth:
            e = noise[b].clamp(-noise_clip, noise_clip) if clip_noise else noise[b]
            a = a + e
        if clip_action:
            a = torch.max(torch.min(a, high), low)
        v1, v2 = q1(next_obs[b:b + 1], a[None])[0].item(), q2(next_obs[b:b + 1], a[None])[0].item()
        done = bool(terminated[b]) or (merge_truncation and bool(truncated[b]))
        out.append(float(rewards[b]) + (gamma if discount else 1.0) * (0.0 if done else combine(v1, v2)))
    return out


def test_td3_target_a_loop_passes():
    verdict = grade(check.td3_target, td3_loop)
    assert verdict and verdict.total >= 10


@pytest.mark.parametrize("kwargs, key", [
    (dict(combine=max), "max-not-min"),
    (dict(combine=lambda x, y: (x + y) / 2), "mean-of-critics"),
    (dict(combine=lambda x, y: x), "one-critic"),
    (dict(clip_noise=False), "noise-not-clipped"),
    (dict(clip_action=False), "action-not-clipped"),
    (dict(smooth=False), "no-smoothing"),
    (dict(merge_truncation=True), "truncation-as-termination"),
    (dict(discount=False), "no-discount"),
])
def test_td3_target_planted_mistakes(kwargs, key):
    verdict = grade(check.td3_target, lambda *args: td3_loop(*args, **kwargs))
    assert not verdict and verdict.failure.mistake == key, verdict


def test_td3_target_the_hand_worked_case_and_an_unknown_mistake():
    verdict = grade(check.td3_target, lambda *args: np.asarray(td3_loop(*args)) + 0.01)
    assert not verdict and verdict.failure.mistake is None and "clip(noise" in verdict.failure.hint
    # the smallest case shows the critics by their formula, not as an object's address
    assert "Q(s, a) = 3" in str(verdict)


# --- SAC's soft target ---


def soft_loop(rewards, q1, q2, log_prob, terminated, truncated, gamma, alpha, sign=-1.0, use_alpha=True,
              combine=min, outside=False, merge_truncation=False):
    """A learner's soft target, one transition at a time."""
    out = []
    for b in range(len(rewards)):
        bonus = sign * (alpha if use_alpha else 1.0) * float(log_prob[b])
        done = bool(terminated[b]) or (merge_truncation and bool(truncated[b]))
        future = 0.0 if done else combine(float(q1[b]), float(q2[b])) + (0.0 if outside else bonus)
        out.append(float(rewards[b]) + (bonus if outside else 0.0) + gamma * future)
    return out


def test_soft_q_target_a_loop_passes_and_alpha_zero_is_td3s_target():
    verdict = grade(check.soft_q_target, soft_loop)
    assert verdict and verdict.total >= 8
    r, q1, q2, lp = (torch.tensor([1.0]), torch.tensor([3.0]), torch.tensor([2.0]), torch.tensor([1.5]))
    no = torch.tensor([False])
    assert soft_loop(r, q1, q2, lp, no, no, 0.9, 0.0) == pytest.approx([2.8])


@pytest.mark.parametrize("kwargs, key", [
    (dict(sign=1.0), "entropy-sign"),
    (dict(use_alpha=False), "no-alpha"),
    (dict(sign=0.0), "no-entropy"),
    (dict(combine=max), "max-not-min"),
    (dict(combine=lambda x, y: (x + y) / 2), "mean-of-critics"),
    (dict(outside=True), "entropy-outside-the-bootstrap"),
    (dict(merge_truncation=True), "truncation-as-termination"),
])
def test_soft_q_target_planted_mistakes(kwargs, key):
    verdict = grade(check.soft_q_target, lambda *args: soft_loop(*args, **kwargs))
    assert not verdict and verdict.failure.mistake == key, verdict

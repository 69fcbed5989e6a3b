"""The autograders: a right answer passes; each planted mistake fails with the hint meant for it.

The planted mistakes are written as a learner would write them (plain loops), not
as the checkers' own models of the mistakes.
"""

import importlib
import inspect
import math
import pathlib
import pkgutil
import re
import subprocess
import sys

import numpy as np
import pytest
import torch

import rlcourse
from rlcourse import check
from rlcourse.mcts import Node

BOOK = pathlib.Path(__file__).parents[1] / "book"


def grade(checker, fn):
    return checker(fn, verbose=False)


# --- the package: one module per chapter ---


def chapter_modules():
    return [importlib.import_module(f"rlcourse.check.{m.name}") for m in pkgutil.iter_modules(check.__path__)
            if not m.name.startswith("_")]


def test_every_grader_is_check_name_and_listed_in_all():
    modules = chapter_modules()
    graders = [name for module in modules for name in module.__all__]
    assert len(modules) == 13 and len(graders) == len(set(graders)) == 28
    assert sorted(check.__all__) == sorted(["Verdict", "Failure", *graders])
    for module in modules:
        public = {name for name, value in vars(module).items() if inspect.isfunction(value)
                  and value.__module__ == module.__name__ and not name.startswith("_")}
        assert public == set(module.__all__), module.__name__
        for name in module.__all__:
            assert getattr(check, name) is getattr(module, name)


def test_the_chapter_modules_are_named_after_the_chapters_and_read_apart_from_the_package_modules():
    chapters = {path.stem for path in BOOK.glob("*.md")}
    elsewhere = {m.name.rsplit(".", 1)[-1] for m in pkgutil.walk_packages(rlcourse.__path__, "rlcourse.")
                 if not m.name.startswith("rlcourse.check.")}
    for module in chapter_modules():
        name = module.__name__.rsplit(".", 1)[-1]
        assert name.endswith("_exercises") and name.removesuffix("_exercises") in chapters, name
        assert name not in elsewhere
    assert "reinforce" in elsewhere and "mcts" in elsewhere  # what the suffix keeps them apart from


def test_each_chapter_calls_the_graders_of_its_own_module():
    for module in chapter_modules():
        chapter = BOOK / (module.__name__.rsplit(".", 1)[-1].removesuffix("_exercises") + ".md")
        used = set(re.findall(r"\bcheck\.([a-z_0-9]+)\(", chapter.read_text(encoding="utf-8")))
        assert used and used <= set(module.__all__), (chapter.name, used)


def test_importing_check_imports_neither_torch_nor_gymnasium():
    code = "import sys; from rlcourse import check; print([m for m in ('torch', 'gymnasium') if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# --- discounted returns ---


def returns_loop(rewards, gamma, off_by_one=False, forward=False):
    out = []
    if forward:
        total = 0.0
        for k, r in enumerate(rewards):
            total += gamma ** k * r
            out.append(total)
        return out
    running = 0.0
    for t in reversed(range(len(rewards))):
        if off_by_one:
            out.append(running)  # appended before adding r_t: R_t misses its own reward
            running = rewards[t] + gamma * running
        else:
            running = rewards[t] + gamma * running
            out.append(running)
    return out[::-1]


def test_discounted_returns_a_loop_and_the_sum_from_the_definition_pass():
    def from_the_definition(rewards, gamma):  # R_t = sum_k gamma^k r_{t+k}, as a matrix of discounts, no loop
        T = len(rewards)
        k = np.arange(T)[None, :] - np.arange(T)[:, None]  # k = t' - t
        return np.where(k >= 0, float(gamma) ** np.maximum(k, 0), 0.0) @ np.asarray(rewards)

    verdict = grade(check.discounted_returns, returns_loop)
    assert verdict and verdict.passed == verdict.total >= 10
    assert grade(check.discounted_returns, from_the_definition)


@pytest.mark.parametrize("mistake, key", [
    (lambda r, g: returns_loop(r, g, off_by_one=True), "off-by-one"),
    (lambda r, g: returns_loop(r, g, forward=True), "forward"),
    (lambda r, g: returns_loop(r, g)[::-1], "reversed"),
    (lambda r, g: returns_loop(r, 1.0), "no-discount"),
    (lambda r, g: [g * x for x in returns_loop(r, g)], "discount-first"),
    (lambda r, g: [returns_loop(r, g)[0]] * len(r), "total"),
])
def test_discounted_returns_planted_mistakes(mistake, key):
    verdict = grade(check.discounted_returns, lambda rewards, gamma: mistake(rewards, gamma))
    assert not verdict and verdict.failure.mistake == key
    assert verdict.failure.hint and verdict.passed < verdict.total


def test_the_smallest_failing_case_is_shown_with_both_values(capsys):
    verdict = check.discounted_returns(lambda rewards, gamma: returns_loop(rewards, gamma, off_by_one=True))
    text = capsys.readouterr().out
    assert verdict.failure.case == "a single step"  # the one-reward episode is the smallest case
    assert "expected: [2.]" in text and "got:      [0.]" in text and "off by one" in text


def test_an_error_in_the_learners_code_is_reported_not_raised():
    verdict = grade(check.discounted_returns, lambda rewards, gamma: 1 / 0)
    assert not verdict and "ZeroDivisionError" in verdict.failure.hint


def test_a_wrong_shape_is_named():
    verdict = grade(check.discounted_returns, lambda rewards, gamma: [0.0])
    assert not verdict and "shape" in verdict.failure.hint


def test_passing_something_else_than_a_function_is_a_clear_error():
    with pytest.raises(TypeError, match="your function itself"):
        check.discounted_returns([1.0, 2.0])


# --- GAE ---


def gae_loop(rewards, values, next_values, terminated, truncated, gamma, lam, mask_terminal=True,
             truncation_is_death=False, cut_at_end=True):
    advantages = [0.0] * len(rewards)
    carry = 0.0
    for t in reversed(range(len(rewards))):
        dead = terminated[t] or (truncation_is_death and truncated[t])
        bootstrap = 0.0 if (dead and mask_terminal) else next_values[t]
        delta = rewards[t] + gamma * bootstrap - values[t]
        if cut_at_end and (terminated[t] or truncated[t]):
            carry = 0.0
        carry = delta + gamma * lam * carry
        advantages[t] = carry
    return advantages


def test_gae_reference_and_a_loop_pass():
    assert grade(check.gae, gae_loop)


@pytest.mark.parametrize("kwargs, key", [
    (dict(mask_terminal=False), "forgotten-terminal-mask"),
    (dict(truncation_is_death=True), "truncation-as-termination"),
    (dict(cut_at_end=False), "leak-across-episodes"),
])
def test_gae_planted_mistakes(kwargs, key):
    verdict = grade(check.gae, lambda *args: gae_loop(*args, **kwargs))
    assert not verdict and verdict.failure.mistake == key, verdict


def test_td_errors():
    def deltas(rewards, values, next_values, terminated, truncated, gamma, forget=False):
        return [r + gamma * (0.0 if d and not forget else nv) - v
                for r, v, nv, d in zip(rewards, values, next_values, terminated)]

    assert grade(check.td_errors, deltas)
    verdict = grade(check.td_errors, lambda *a: deltas(*a, forget=True))
    assert verdict.failure.mistake == "forgotten-terminal-mask"


# --- losses ---


def clip_loss(log_probs, old_log_probs, advantages, clip_eps, sign=-1, pick=torch.min):
    ratio = torch.exp(log_probs - old_log_probs)
    return sign * pick(ratio * advantages, torch.clamp(ratio, 1 - clip_eps, 1 + clip_eps) * advantages).mean()


def clip_loss_loop(log_probs, old_log_probs, advantages, clip_eps, clip=True, both=True, log_ratio=False,
                   total=False):
    """A learner's clipped loss, one sample at a time; the flags plant one mistake each."""
    terms = []
    for new, old, adv in zip(log_probs, old_log_probs, advantages):
        ratio = new - old if log_ratio else torch.exp(new - old)
        clipped = torch.clamp(ratio, 1 - clip_eps, 1 + clip_eps) if clip else ratio
        terms.append(torch.min(ratio * adv, clipped * adv) if both else clipped * adv)
    surrogate = torch.stack(terms).sum() if total else torch.stack(terms).mean()
    return -surrogate


def test_ppo_clip_loss_a_vectorised_and_a_per_sample_version_pass():
    assert grade(check.ppo_clip_loss, clip_loss)
    verdict = grade(check.ppo_clip_loss, clip_loss_loop)
    assert verdict and verdict.total >= 10


@pytest.mark.parametrize("mistake, key", [
    (lambda *a: clip_loss(*a, sign=+1), "wrong-sign"),
    (lambda *a: clip_loss(*a, pick=torch.max), "max-instead-of-min"),
    (lambda *a: clip_loss_loop(*a, both=False), "clipped-only"),
    (lambda *a: clip_loss_loop(*a, clip=False), "unclipped"),
    (lambda *a: clip_loss_loop(*a, log_ratio=True), "log-ratio"),
    (lambda *a: clip_loss_loop(*a, total=True), "sum"),
])
def test_ppo_clip_loss_planted_mistakes(mistake, key):
    verdict = grade(check.ppo_clip_loss, mistake)
    assert not verdict and verdict.failure.mistake == key, verdict


def test_a_detached_loss_is_caught():
    verdict = grade(check.ppo_clip_loss, lambda *a: clip_loss(*a).detach())
    assert not verdict and "no gradient" in verdict.failure.hint


def test_reinforce_loss():
    assert grade(check.reinforce_loss, lambda log_probs, returns: -(log_probs * returns).sum())
    verdict = grade(check.reinforce_loss, lambda log_probs, returns: (log_probs * returns).sum())
    assert verdict.failure.mistake == "wrong-sign"


def test_approx_kl():
    def kl(log_probs, old_log_probs):
        r = torch.exp(log_probs - old_log_probs)
        return ((r - 1) - torch.log(r)).mean().item()

    assert grade(check.approx_kl, kl)
    assert grade(check.approx_kl, lambda lp, old: (old - lp).mean().item()).failure.mistake == "log-ratio-mean"


def test_alphazero_loss():
    def loss(logits, values, pi, z, log=True):
        logp = torch.log_softmax(logits, dim=1) if log else torch.softmax(logits, dim=1)
        return torch.mean((z - values) ** 2) - torch.mean(torch.sum(pi * logp, dim=1))

    assert grade(check.alphazero_loss, loss)
    assert grade(check.alphazero_loss, lambda *a: loss(*a, log=False)).failure.mistake == "softmax-not-log"


# --- search ---


def test_puct_score():
    assert grade(check.puct_score, lambda q, prior, parent_visits, visits, c:
                 q + c * prior * math.sqrt(parent_visits) / (1 + visits))
    verdict = grade(check.puct_score, lambda q, prior, parent_visits, visits, c:  # the parent's view, not the child's
                    -q + c * prior * math.sqrt(parent_visits) / (1 + visits))
    assert not verdict and verdict.failure.mistake == "minus-q"
    verdict = grade(check.puct_score, lambda q, prior, parent_visits, visits, c:
                    q + c * prior * parent_visits / (1 + visits))
    assert not verdict and verdict.failure.mistake == "no-sqrt"
    verdict = grade(check.puct_score, lambda q, prior, parent_visits, visits, c:
                    q + c * prior * parent_visits ** 0.5 / max(visits, 1e-12))
    assert not verdict and verdict.failure.mistake == "no-plus-one"
    verdict = grade(check.puct_score, lambda q, prior, parent_visits, visits, c:  # raises at visits 0
                    q + c * prior * math.sqrt(parent_visits) / visits)
    assert not verdict and verdict.failure.mistake == "no-plus-one"
    verdict = grade(check.puct_score, lambda q, prior, parent_visits, visits, c:
                    q + c * math.sqrt(parent_visits) / (1 + visits))
    assert verdict.failure.mistake == "no-prior"


def test_uct_score():
    def uct(q, parent_visits, visits, c):
        if visits == 0:
            return float("inf")
        return q + c * math.sqrt(math.log(parent_visits) / visits)

    assert grade(check.uct_score, uct)
    assert grade(check.uct_score, lambda q, n, v, c: uct(q, n, max(v, 1), c)).failure.mistake == "no-infinity"


def backup_loop(path, value, flip=True):
    for node in path[::-1]:
        node.visits += 1
        if flip:
            value = -value
            node.value_sum += value
        else:
            node.value_sum -= value


def test_mcts_backup():
    assert grade(check.mcts_backup, backup_loop)
    verdict = grade(check.mcts_backup, lambda path, value: backup_loop(path, value, flip=False))
    assert not verdict and verdict.failure.mistake == "no-sign-flip"
    assert verdict.failure.case.startswith("hand-worked")  # a root alone cannot tell: its flip is its own
    assert isinstance(verdict.failure.expected, list) and "visits" in verdict.failure.expected[0]


def test_mcts_backup_hand_worked_case_and_a_learner_who_gets_it_wrong():
    from rlcourse.mcts import backup

    root, child, grandchild = Node(None), Node(None), Node(None)
    backup([root, child, grandchild], 1.0)  # good for the mover at the leaf, so bad for who moved into it
    # The leaf stores -1 (its mover is happy, who moved into it is not), and the sign flips at each level up.
    assert [(n.visits, n.value_sum) for n in (root, child, grandchild)] == [(1, -1.0), (1, 1.0), (1, -1.0)]

    def leaf_view_everywhere(path, value):  # a learner who stores the leaf mover's view at every level
        for node in path:
            node.visits += 1
            node.value_sum += value

    verdict = grade(check.mcts_backup, leaf_view_everywhere)
    assert not verdict and "value = -value" in verdict.failure.hint  # caught on the smallest case, fix named


def test_visit_policy():
    def pi(counts, temperature):
        counts = np.asarray(counts, dtype=float)
        if temperature == 0:
            best = (counts == counts.max()).astype(float)
            return best / best.sum()
        p = counts ** (1 / temperature)
        return p / p.sum()

    assert grade(check.visit_policy, pi)
    verdict = grade(check.visit_policy, lambda c, t: pi(c, 1 / t) if t else pi(c, 0))
    assert verdict.failure.mistake == "power-tau"


def test_shaping_reward():
    def shaping(phi_s, phi_next, gamma, terminated, forget_terminal=False):
        return [gamma * (0.0 if d and not forget_terminal else pn) - ps
                for ps, pn, d in zip(phi_s, phi_next, terminated)]

    assert grade(check.shaping_reward, shaping)
    verdict = grade(check.shaping_reward, lambda *a: shaping(*a, forget_terminal=True))
    assert verdict.failure.mistake == "terminal-potential"


def test_four_in_a_row():
    def walk(board, row, col, directions=((0, 1), (1, 0), (1, 1), (1, -1)), needed=4, signs=(1, -1)):
        """A learner's loop, written apart from the checker's reference."""
        player = board[row, col]
        for dr, dc in directions:
            run = 1
            for sign in signs:
                r, c = row + sign * dr, col + sign * dc
                while 0 <= r < 6 and 0 <= c < 7 and board[r, c] == player:
                    run, r, c = run + 1, r + sign * dr, c + sign * dc
            if run >= needed:
                return True
        return False

    assert grade(check.four_in_a_row, walk)
    verdict = grade(check.four_in_a_row, lambda b, r, c: walk(b, r, c, ((0, 1), (1, 0), (1, 1))))
    assert not verdict and verdict.failure.mistake == "anti-diagonal"
    verdict = grade(check.four_in_a_row, lambda b, r, c: walk(b, r, c, needed=3))
    assert not verdict and verdict.failure.mistake == "three"
    verdict = grade(check.four_in_a_row, lambda b, r, c: walk(b, r, c, signs=(1,)))
    assert not verdict and verdict.failure.mistake == "one-way"

    def flat_scan(board, row, col):  # a learner's version over the flattened board: wraps around the edges
        cells, player, i = board.ravel(), board[row, col], row * 7 + col
        for step in (1, 7, 8, 6):
            count = 1
            for sign in (1, -1):
                j = i + sign * step
                while 0 <= j < 42 and cells[j] == player:
                    count, j = count + 1, j + sign * step
            if count >= 4:
                return True
        return False

    verdict = grade(check.four_in_a_row, flat_scan)
    assert not verdict and "wrap" in verdict.failure.case


def test_mirror():
    assert grade(check.mirror, lambda planes, pi: (planes[:, :, ::-1], pi[::-1]))
    verdict = grade(check.mirror, lambda planes, pi: (np.flip(planes, axis=2), pi))
    assert verdict.failure.mistake == "policy-not-mirrored"


# --- dynamic programming ---


def dp_backup_loop(P, R, V, policy, gamma, terminal, discount=True, discount_reward=False, mask_next=True,
                zero_own=True, use_max=False, weigh_by_policy=True, transposed=False):
    """A learner's Bellman expectation backup, written with plain loops; the flags plant one mistake each."""
    n_states, n_actions = len(R), len(R[0])
    g = gamma if discount else 1.0
    new = []
    for s in range(n_states):
        if zero_own and terminal[s]:
            new.append(0.0)
            continue
        q = []
        for a in range(n_actions):
            future = 0.0
            for s2 in range(n_states):
                p = P[s2][a][s] if transposed else P[s][a][s2]
                future += p * (0.0 if (mask_next and terminal[s2]) else V[s2])
            q.append(g * (R[s][a] + future) if discount_reward else R[s][a] + g * future)
        if use_max:
            new.append(max(q))
        elif weigh_by_policy:
            new.append(sum(policy[s][a] * q[a] for a in range(n_actions)))
        else:
            new.append(sum(q) / n_actions)
    return new


def test_bellman_backup_a_loop_and_a_vectorised_version_pass():
    assert grade(check.bellman_backup, dp_backup_loop)

    def vectorised(P, R, V, policy, gamma, terminal):  # written apart from the checker's reference
        V_next = np.where(terminal, 0.0, V)
        q = R + gamma * np.einsum("sat,t->sa", P, V_next)
        return np.where(terminal, 0.0, (policy * q).sum(axis=1))

    verdict = grade(check.bellman_backup, vectorised)
    assert verdict and verdict.total >= 10


@pytest.mark.parametrize("kwargs, key, words", [
    (dict(discount=False), "no-discount", "gamma is missing"),
    (dict(discount_reward=True), "discount-reward", "not the reward"),
    (dict(mask_next=False, zero_own=False), "terminal-ignored", "worth 0"),
    (dict(mask_next=False), "terminal-next-value", "V(s') by 0"),
    (dict(zero_own=False), "terminal-own-value", "episode is over"),
    (dict(use_max=True), "max-not-expectation", "optimality backup"),
    (dict(weigh_by_policy=False), "policy-ignored", "pi(a|s)"),
    (dict(transposed=True), "transposed-P", "P[s, a, s']"),
])
def test_bellman_backup_planted_mistakes(kwargs, key, words):
    verdict = grade(check.bellman_backup, lambda *args: dp_backup_loop(*args, **kwargs))
    assert not verdict and verdict.failure.mistake == key, verdict
    assert words in verdict.failure.hint


def test_bellman_backup_shows_frozen_lake_by_shape_not_in_full():
    verdict = grade(check.bellman_backup, lambda P, R, V, policy, gamma, terminal:
                    dp_backup_loop(P, R, V, policy, gamma, terminal) if len(R) < 16 else np.zeros(len(R)))
    assert not verdict and "FrozenLake" in verdict.failure.case
    assert verdict.failure.inputs["P"] == "an array of shape (16, 4, 16)"


def evaluation_loop(P, R, policy, gamma, terminal, sweeps, extra_sweeps=0, in_place=False, **backup_kwargs):
    """A learner's iterative policy evaluation: `sweeps` synchronous backups from V = 0."""
    V = [0.0] * len(R)
    for _ in range(sweeps + extra_sweeps):
        if in_place:
            for s in range(len(R)):
                V[s] = dp_backup_loop(P, R, V, policy, gamma, terminal, **backup_kwargs)[s]
        else:
            V = dp_backup_loop(P, R, V, policy, gamma, terminal, **backup_kwargs)
    return V


def test_policy_evaluation_a_correct_loop_passes():
    assert grade(check.policy_evaluation, evaluation_loop)

    def while_loop(P, R, policy, gamma, terminal, sweeps):  # another correct shape: a counter and a matrix
        live = ~np.asarray(terminal)
        P_pi = np.einsum("sa,sat->st", policy, P) * live[None, :]
        r_pi = (policy * R).sum(axis=1)
        V, k = np.zeros(len(R)), 0
        while k < sweeps:
            V = np.where(live, r_pi + gamma * P_pi @ V, 0.0)
            k += 1
        return V

    assert grade(check.policy_evaluation, while_loop)


@pytest.mark.parametrize("kwargs, key", [
    (dict(extra_sweeps=1), "one-sweep-too-many"),
    (dict(extra_sweeps=-1), "one-sweep-too-few"),
    (dict(in_place=True), "in-place"),
    (dict(discount=False), "no-discount"),
    (dict(mask_next=False, zero_own=False), "terminal-ignored"),
    (dict(use_max=True), "max-not-expectation"),
    (dict(weigh_by_policy=False), "policy-ignored"),
])
def test_policy_evaluation_planted_mistakes(kwargs, key):
    verdict = grade(check.policy_evaluation, lambda *args: evaluation_loop(*args, **kwargs))
    assert not verdict and verdict.failure.mistake == key, verdict
    assert verdict.failure.hint and verdict.passed < verdict.total


def test_policy_evaluation_an_off_by_one_is_shown_on_the_smallest_case(capsys):
    def starts_at_one(P, R, policy, gamma, terminal, sweeps):  # `for k in range(1, sweeps)`: one sweep short
        V = [0.0] * len(R)
        for _ in range(1, sweeps):
            V = dp_backup_loop(P, R, V, policy, gamma, terminal)
        return V

    verdict = check.policy_evaluation(starts_at_one)
    text = capsys.readouterr().out
    assert verdict.failure.mistake == "one-sweep-too-few" and "one sweep too few" in text
    assert "one state" in verdict.failure.case  # the smallest case it gets wrong (0 sweeps come out right)


# --- bandits ---


def ucb_loop(means, counts, factor=2.0, log=math.log, infinity=True, sign=1.0):
    n = sum(counts)
    out = []
    for mean, count in zip(means, counts):
        if count == 0 and infinity:
            out.append(math.inf)
        else:
            out.append(mean + sign * math.sqrt(factor * log(n) / max(count, 1)))
    return out


def test_ucb1_index_a_loop_and_a_vectorised_version_pass():
    def vectorised(means, counts):  # written apart from the checker's reference
        bonus = np.sqrt(2 * np.log(counts.sum()) / np.maximum(counts, 1))
        return np.where(counts == 0, np.inf, means + bonus)

    assert grade(check.ucb1_index, ucb_loop)
    assert grade(check.ucb1_index, vectorised)


@pytest.mark.parametrize("kwargs, key", [
    (dict(factor=1.0), "no-factor-2"),
    (dict(log=math.log10), "log10"),
    (dict(infinity=False), "no-infinity"),
    (dict(sign=-1.0), "minus-bonus"),
])
def test_ucb1_index_planted_mistakes(kwargs, key):
    verdict = grade(check.ucb1_index, lambda means, counts: ucb_loop(means, counts, **kwargs))
    assert not verdict and verdict.failure.mistake == key, verdict


def test_ucb1_index_a_nan_for_an_unpulled_arm_gets_the_infinity_hint():
    def vectorised(means, counts):  # 0 / 0 at an unpulled arm gives nan, and nan is not +inf
        with np.errstate(divide="ignore", invalid="ignore"):
            return means + np.sqrt(2 * np.log(counts.sum()) / counts) * (counts > 0)

    verdict = grade(check.ucb1_index, vectorised)
    assert not verdict and "inf" in verdict.failure.hint


# --- value-based learning ---


def td_target_loop(rewards, next_q, terminated, truncated, gamma, mask=True, cut_at_limit=False, use_mean=False,
                   batch_max=False, inverted=False):
    """A learner's DQN target, one transition at a time."""
    targets = []
    for t in range(len(rewards)):
        best = sum(next_q[t]) / len(next_q[t]) if use_mean else max(next_q[t])
        if batch_max:
            best = max(max(row) for row in next_q)
        ended = terminated[t] or (cut_at_limit and truncated[t])
        if inverted:
            ended = not terminated[t]
        targets.append(rewards[t] + (0.0 if ended and mask else gamma * best))
    return targets


def test_td_target_a_loop_and_a_torch_version_pass():
    def with_torch(rewards, next_q, terminated, truncated, gamma):  # a tensor out, as in a DQN update
        rewards, next_q = torch.as_tensor(rewards), torch.as_tensor(next_q)
        alive = 1.0 - torch.as_tensor(terminated, dtype=torch.float64)
        return rewards + gamma * alive * next_q.max(dim=-1).values

    assert grade(check.td_target, td_target_loop)
    verdict = grade(check.td_target, with_torch)
    assert verdict and verdict.total >= 10


@pytest.mark.parametrize("kwargs, key", [
    (dict(mask=False), "forgotten-terminal-mask"),
    (dict(cut_at_limit=True), "truncation-as-termination"),
    (dict(use_mean=True), "mean-not-max"),
    (dict(batch_max=True), "max-over-batch"),
    (dict(inverted=True), "mask-inverted"),
])
def test_td_target_planted_mistakes(kwargs, key):
    verdict = grade(check.td_target, lambda *args: td_target_loop(*args, **kwargs))
    assert not verdict and verdict.failure.mistake == key, verdict
    assert verdict.failure.hint and verdict.passed < verdict.total


def test_td_target_a_forgotten_discount_is_named_on_the_smallest_case(capsys):
    verdict = check.td_target(lambda r, q, te, tr, g: td_target_loop(r, q, te, tr, 1.0))
    text = capsys.readouterr().out
    assert verdict.failure.mistake == "no-discount" and "gamma is missing" in text
    assert verdict.failure.case.startswith("a single step that does not end")


def double_target_loop(rewards, next_q_online, next_q_target, terminated, truncated, gamma, picker="online",
                       valuer="target", mask=True):
    targets = []
    for t in range(len(rewards)):
        pick_from = next_q_online[t] if picker == "online" else next_q_target[t]
        best = max(range(len(pick_from)), key=lambda a: pick_from[a])
        value = (next_q_target[t] if valuer == "target" else next_q_online[t])[best]
        targets.append(rewards[t] + (0.0 if terminated[t] and mask else gamma * value))
    return targets


def test_double_q_target_a_loop_passes():
    assert grade(check.double_q_target, double_target_loop)


@pytest.mark.parametrize("kwargs, key", [
    (dict(picker="target"), "plain-dqn"),
    (dict(valuer="online"), "online-values"),
    (dict(picker="target", valuer="online"), "swapped-networks"),
    (dict(mask=False), "forgotten-terminal-mask"),
])
def test_double_q_target_planted_mistakes(kwargs, key):
    verdict = grade(check.double_q_target, lambda *args: double_target_loop(*args, **kwargs))
    assert not verdict and verdict.failure.mistake == key, verdict


def epsilon_greedy_loop(q_values, epsilon, rng, compare="<", exclude_greedy=False, pick=max):
    """A learner's epsilon-greedy: one uniform draw decides whether to explore."""
    greedy = pick(range(len(q_values)), key=lambda a: q_values[a])
    explore = rng.random() < epsilon if compare == "<" else rng.random() > epsilon
    if explore:
        if exclude_greedy:
            others = [a for a in range(len(q_values)) if a != greedy]
            return others[int(rng.integers(len(others)))]
        return int(rng.integers(len(q_values)))
    return greedy


def test_epsilon_greedy_a_loop_and_the_library_pass():
    from rlcourse.exploration import epsilon_greedy_action

    assert grade(check.epsilon_greedy, epsilon_greedy_loop)
    assert grade(check.epsilon_greedy, epsilon_greedy_action)


@pytest.mark.parametrize("kwargs, key", [
    (dict(compare=">"), "inverted"),
    (dict(exclude_greedy=True), "explores-non-greedy-only"),
    (dict(pick=min), "argmin"),
])
def test_epsilon_greedy_planted_mistakes(kwargs, key):
    verdict = grade(check.epsilon_greedy, lambda q, e, rng: epsilon_greedy_loop(q, e, rng, **kwargs))
    assert not verdict and verdict.failure.mistake == key, verdict


def test_epsilon_greedy_never_and_always_exploring_are_named():
    never = grade(check.epsilon_greedy, lambda q, e, rng: int(np.argmax(q)))
    always = grade(check.epsilon_greedy, lambda q, e, rng: int(rng.integers(len(q))))
    assert never.failure.mistake == "never-explores" and always.failure.mistake == "always-explores"


def test_epsilon_greedy_an_action_out_of_range_is_reported(capsys):
    verdict = check.epsilon_greedy(lambda q, e, rng: len(q))
    assert not verdict and "an action is an int in 0.." in verdict.failure.hint
    assert "frequencies" not in capsys.readouterr().out


def test_epsilon_greedy_an_error_on_one_case_names_no_mistake():
    def uniform_or_broken(q, e, rng):  # uniform (always-explores) where epsilon > 0, an array where it is 0
        return int(rng.integers(len(q))) if e > 0 else q

    verdict = grade(check.epsilon_greedy, uniform_or_broken)  # not "always-explores": an error rules it out
    assert not verdict and verdict.failure.mistake is None and verdict.failure.hint.startswith("with probability")
    always = grade(check.epsilon_greedy, lambda q, e, rng: int(rng.integers(len(q))))
    assert always.failure.mistake == "always-explores" and always.failure.case == verdict.failure.case


def test_epsilon_greedy_shows_probabilities_against_frequencies_and_not_the_seed():
    verdict = grade(check.epsilon_greedy, lambda q, e, rng: epsilon_greedy_loop(q, e, rng, pick=min))
    assert verdict.failure.mistake == "argmin" and set(verdict.failure.inputs) == {"q_values", "epsilon"}
    assert verdict.failure.expected == "probabilities [0.25, 0.75]"
    assert verdict.failure.actual.startswith("frequencies [") and verdict.failure.actual.endswith("over 3000 calls")

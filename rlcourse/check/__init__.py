r"""Autograders for the book's exercises: your function against the package's reference.

Each checker takes the function you wrote, runs it on many cases (hand-worked
ones, edge cases, random ones), prints a short verdict and returns it as a
:class:`Verdict`. When a case fails, the verdict shows the *smallest* failing
case, the expected and the actual values, and a hint: the checker also runs a
list of common mistakes on the same cases, and if your outputs match one of them,
the hint names it.

>>> import numpy as np
>>> from rlcourse import check
>>> def my_returns(rewards, gamma):
...     out, running = [], 0.0
...     for r in reversed(rewards):
...         running = r + gamma * running
...         out.append(running)
...     return out[::-1]
>>> verdict = check.discounted_returns(my_returns)  # doctest: +ELLIPSIS
discounted_returns: all ... cases passed.
>>> bool(verdict)
True

Every checker is ``check.NAME``; each chapter's live in the module named after
the chapter's file, ``book/CHAPTER.md`` in ``rlcourse.check.CHAPTER_exercises``
(``rlcourse.check.mdp_exercises`` for ``book/mdp.md``), and what they share (the
cases, the verdict, the grading loop) in ``rlcourse.check._grading``.
"""

from rlcourse.check._grading import Failure, Verdict
from rlcourse.check.actor_critic_exercises import gae, td_errors
from rlcourse.check.bandits_exercises import ucb1_index
from rlcourse.check.concepts_exercises import discounted_returns, shaping_reward
from rlcourse.check.connect_four_exercises import four_in_a_row, mirror
from rlcourse.check.function_approximation_exercises import lstd, semi_gradient_td_update
from rlcourse.check.mc_td_exercises import first_visit_mc, lambda_return
from rlcourse.check.mcts_exercises import mcts_backup, puct_score, uct_score
from rlcourse.check.mdp_exercises import bellman_backup, policy_evaluation, q_optimality_backup
from rlcourse.check.offpolicy_actor_critic_exercises import soft_q_target, squashed_log_prob, td3_target
from rlcourse.check.ppo_exercises import approx_kl, ppo_clip_loss
from rlcourse.check.reinforce_exercises import reinforce_loss
from rlcourse.check.selfplay_exercises import alphazero_loss, visit_policy
from rlcourse.check.value_based_exercises import double_q_target, epsilon_greedy, td_target

__all__ = ["Verdict", "Failure",
           "discounted_returns", "shaping_reward",  # concepts
           "ucb1_index",  # bandits
           "bellman_backup", "policy_evaluation", "q_optimality_backup",  # mdp
           "first_visit_mc", "lambda_return",  # mc_td
           "semi_gradient_td_update", "lstd",  # function_approximation
           "td_target", "epsilon_greedy", "double_q_target",  # value_based
           "reinforce_loss",  # reinforce
           "td_errors", "gae",  # actor_critic
           "ppo_clip_loss", "approx_kl",  # ppo
           "squashed_log_prob", "td3_target", "soft_q_target",  # offpolicy_actor_critic
           "mcts_backup", "uct_score", "puct_score",  # mcts
           "visit_policy", "alphazero_loss",  # selfplay
           "four_in_a_row", "mirror"]  # connect_four

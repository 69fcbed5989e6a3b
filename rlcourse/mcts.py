r"""Monte Carlo tree search, with random playouts (UCT) or with priors from a network (PUCT).

Each simulation runs four phases:

1. **selection**: from the root, repeatedly pick the child maximizing
   :math:`Q(s, a) + U(s, a)` until reaching a node not yet expanded;
   UCT uses :math:`U = c \sqrt{\ln N(s) / N(s, a)}` (unvisited children first),
   PUCT uses :math:`U = c\, P(s, a) \sqrt{N(s)} / (1 + N(s, a))`: the bonus favours
   a high prior and few visits at first, and gives way to the action value;
   equal scores go to the first child in a random order drawn when the node was expanded;
2. **expansion**: create the leaf's children (with the estimator's priors);
3. **evaluation**: the leaf's value to its player to move, from the estimator
   (a random playout, a network, or a mix);
4. **backup**: add the value to every node on the path, flipping its sign at each
   level, since the players alternate.

A node's statistics are from the point of view of the player who chose the move
*into* it, so a parent simply maximizes over its children. The final move is
the most visited child: visit counts average over many simulations, while the
highest value can belong to a child seen only a few times.

>>> import numpy as np
>>> from rlcourse.games import TicTacToe
>>> game = TicTacToe()
>>> s = game.initial_state()
>>> # X has 0 and 1, O has 3 and 4: X to move wins at 2
>>> for a in (0, 3, 1, 4):
...     s = game.next_state(s, a)
>>> counts = MCTS(game, RandomPlayouts(game), n_simulations=200,
...               rng=np.random.default_rng(0)).search(s)
>>> int(counts.argmax()), int(counts.sum())
(2, 200)
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from rlcourse.errors import PositionError
from rlcourse.games.base import Game, State
from rlcourse.validation import check_choice, check_positive, check_unit_interval

__all__ = ["Node", "backup", "MCTS", "RandomPlayouts", "terminal_value", "uct_score", "puct_score", "MCTSPlayer"]


def uct_score(q: float, parent_visits: int, visits: int, c: float) -> float:
    r"""UCT: :math:`Q + c \sqrt{\ln N_\text{parent} / N}`, and :math:`+\infty` for an unvisited child.

    >>> round(uct_score(0.5, parent_visits=10, visits=2, c=1.4), 4)
    2.0022
    """
    return math.inf if visits == 0 else q + c * math.sqrt(math.log(parent_visits) / visits)


def puct_score(q: float, prior: float, parent_visits: int, visits: int, c: float) -> float:
    r"""PUCT: :math:`Q + c\, P \sqrt{N_\text{parent}} / (1 + N)`.

    >>> # 1.5 * 0.5 * 4 / 1
    >>> puct_score(0.0, prior=0.5, parent_visits=16, visits=0, c=1.5)
    3.0
    """
    return q + c * prior * math.sqrt(parent_visits) / (1 + visits)


def terminal_value(state: State) -> float:
    """Value of a finished game to the player to move there: 0 for a draw, -1 otherwise (the opponent just won)."""
    return 0.0 if state.winner == 0 else -1.0


def backup(path: list[Node], value: float) -> None:
    """Backup: add one visit and ``value`` to every node of ``path`` (root first), flipping the sign at each level.

    ``value`` is the leaf's value to its player to move; each node stores the view of
    the player who moved *into* it, so the sign flips before every addition, starting
    at the leaf.

    >>> root, child = Node(None), Node(None)
    >>> backup([root, child], 1.0)  # good for the player to move at the child...
    >>> # ...so bad for the one who moved into it
    >>> (child.visits, child.value_sum), (root.visits, root.value_sum)
    ((1, -1.0), (1, 1.0))
    """
    for node in reversed(path):
        node.visits += 1
        value = -value
        node.value_sum += value


class Node:
    """One position in the tree; ``visits`` and ``value_sum`` are from the view of the player who moved into it.

    A child's ``state`` stays ``None`` until the search first selects it (then it is
    the parent's state after ``action``): most children of an expanded node are never
    visited, and computing their positions up front was a third of the search's time.
    """

    __slots__ = ("state", "action", "prior", "visits", "value_sum", "children")

    def __init__(self, state: State | None, prior: float = 1.0, action: int | None = None):
        self.state, self.action, self.prior = state, action, prior
        self.visits, self.value_sum = 0, 0.0
        self.children: dict[int, Node] | None = None  # None until expanded

    @property
    def q(self) -> float:
        return self.value_sum / self.visits if self.visits else 0.0


class RandomPlayouts:
    """The pure-MCTS estimator: uniform priors over legal moves, value of one random playout to the leaf's mover.

    The playout is the game's :meth:`~rlcourse.games.Game.random_playout`, which runs on
    bitboards: it is most of a pure search's time.
    """

    def __init__(self, game: Game):
        self.game = game

    def __call__(self, state: State, rng: np.random.Generator) -> tuple[np.ndarray, float]:
        legal = self.game.legal_mask(state)
        priors = legal / legal.sum()
        winner = self.game.random_playout(state, rng)
        value = 0.0 if winner == 0 else (1.0 if winner == state.player else -1.0)
        return priors, value


class MCTS:
    """Tree search from a root position.

    Args:
        game: the rules.
        estimator: ``(state, rng) -> (priors (n_actions,), value to the mover)`` for non-terminal leaves.
        n_simulations: simulations per search.
        c: exploration constant (UCT's :math:`c`, PUCT's :math:`c_\text{puct}`).
        rule: ``"uct"`` or ``"puct"``.
        dirichlet_alpha: if set, mix :math:`\text{Dir}(\alpha)` noise into the root priors with weight
            ``noise_weight`` (AlphaZero's exploration in self-play).
        rng: the random generator (playouts, noise, tie-breaking).
    """

    def __init__(self, game: Game, estimator: Callable, n_simulations: int = 200, c: float = 1.4,
                 rule: str = "uct", dirichlet_alpha: float | None = None, noise_weight: float = 0.25,
                 rng: np.random.Generator | None = None):
        n_simulations = check_positive("n_simulations", n_simulations)
        rule = check_choice("rule", rule, ("uct", "puct"))
        noise_weight = check_unit_interval("noise_weight", noise_weight)
        self.game, self.estimator, self.n_simulations, self.c, self.rule = game, estimator, n_simulations, c, rule
        self.dirichlet_alpha, self.noise_weight = dirichlet_alpha, noise_weight
        self.rng = rng if rng is not None else np.random.default_rng()
        self.root: Node | None = None

    def _expand(self, node: Node, priors: np.ndarray, actions: list[int] | None = None) -> None:
        """Create ``node``'s children (one per legal move, or per move of ``actions``), in a random order:
        :meth:`_select_child` keeps the first of equal scores, so this one shuffle breaks every tie at this
        node at random (as OpenSpiel's MCTS does)."""
        actions = self.game.legal_actions(node.state).tolist() if actions is None else list(actions)
        self.rng.shuffle(actions)
        p = priors.tolist()
        node.children = {a: Node(None, p[a], a) for a in actions}

    def _select_child(self, node: Node) -> Node:
        r"""The child of highest :func:`uct_score` or :func:`puct_score` (the first one, among equals).

        The scores are those functions written out in the loop, term for term (the tests
        check they agree): a search spends much of its time here, and a call per child
        costs more than the arithmetic. The parent's terms (:math:`\ln N`, :math:`\sqrt N`)
        are computed once, and UCT stops at the first unvisited child (its score is infinite).
        """
        best, best_score, c = None, -math.inf, self.c
        if self.rule == "uct":
            log_n = math.log(node.visits)
            for child in node.children.values():
                n = child.visits
                if n == 0:
                    return child
                score = child.value_sum / n + c * math.sqrt(log_n / n)
                if score > best_score:
                    best, best_score = child, score
        else:
            sqrt_n = math.sqrt(node.visits)
            for child in node.children.values():
                n = child.visits
                score = (child.value_sum / n if n else 0.0) + c * child.prior * sqrt_n / (1 + n)
                if score > best_score:
                    best, best_score = child, score
        return best

    def start(self, state: State, priors: np.ndarray, actions: list[int] | None = None) -> Node:
        """Make a new root for ``state`` with the estimator's ``priors`` (noised if Dirichlet noise is on), whose
        children are the legal moves or those of ``actions``."""
        if state.winner is not None:
            raise PositionError("cannot search from a finished game")
        if self.dirichlet_alpha is not None:
            legal = self.game.legal_actions(state)
            noise = np.zeros_like(priors)
            noise[legal] = self.rng.dirichlet([self.dirichlet_alpha] * len(legal))
            priors = (1 - self.noise_weight) * priors + self.noise_weight * noise
        root = self.root = Node(state)
        self._expand(root, priors, actions)
        root.visits = 1
        return root

    def select_leaf(self) -> list[Node]:
        """Selection: walk from the root to a leaf (no recursion); return the path, root first."""
        node, path = self.root, [self.root]
        while node.children:
            parent, node = node, self._select_child(node)
            if node.state is None:  # first visit: the position is made now
                node.state = self.game.next_state(parent.state, node.action)
            path.append(node)
        return path

    def expand_and_backup(self, path: list[Node], priors: np.ndarray | None, value: float,
                          actions: list[int] | None = None) -> None:
        """Expansion with ``priors`` (ignored at a finished game; children for the legal moves or those of
        ``actions``) and :func:`backup` of ``value``, the leaf's value to its player to move."""
        leaf = path[-1]
        if leaf.state.winner is None:
            self._expand(leaf, priors, actions)
        backup(path, value)

    def visit_counts(self) -> np.ndarray:
        """The root's visit counts per action, ``(n_actions,)``."""
        counts = np.zeros(self.game.n_actions)
        for a, child in self.root.children.items():
            counts[a] = child.visits
        return counts

    def search(self, state: State) -> np.ndarray:
        """Run the simulations from ``state``; return the root's visit counts, ``(n_actions,)``."""
        self.start(state, self.estimator(state, self.rng)[0])
        for _ in range(self.n_simulations):
            path = self.select_leaf()  # 1. selection
            leaf = path[-1].state
            if leaf.winner is not None:  # 2-3. expansion and evaluation
                priors, value = None, terminal_value(leaf)
            else:
                priors, value = self.estimator(leaf, self.rng)
            self.expand_and_backup(path, priors, value)  # 4. backup
        return self.visit_counts()


class MCTSPlayer:
    """Plays the most visited move of an MCTS search (pure UCT with random playouts unless told otherwise)."""

    def __init__(self, n_simulations: int, estimator: Callable | None = None, rule: str = "uct", c: float = 1.4):
        self.n_simulations, self.estimator, self.rule, self.c = n_simulations, estimator, rule, c
        self.name = f"mcts:{n_simulations}"

    def act(self, game: Game, state: State, rng: np.random.Generator) -> int:
        estimator = self.estimator if self.estimator is not None else RandomPlayouts(game)
        counts = MCTS(game, estimator, self.n_simulations, self.c, self.rule, rng=rng).search(state)
        best = np.flatnonzero(counts == counts.max())
        return int(rng.choice(best))

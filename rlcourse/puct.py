r"""The search of AlphaZero: PUCT guided by a policy-value network, run for many positions at once.

A network :math:`f_\theta(s) = (\mathbf{p}, v)` gives every node of a PUCT search
(:class:`rlcourse.mcts.MCTS`, rule ``"puct"``) its priors :math:`\mathbf{p}` and
every leaf its value :math:`v`, in place of random playouts. One search asks the
network once per simulation; :func:`search_batch` runs ``B`` searches side by side
and evaluates the ``B`` leaves they reach in one forward pass, so that a batch costs
``simulations`` forward passes, not ``B * simulations``. On top of it:

- :func:`play_games` plays many games at once, every move chosen by such a search,
  and records the training examples of self-play; :func:`self_play_chunk` is one
  batch of self-play games from one seed, the unit of work of a self-play worker
  (:mod:`rlcourse.backends`);
- :class:`AlphaZeroPlayer` is a trained network as a player: the most visited move
  of its search, with no noise (for :mod:`rlcourse.arena` and :mod:`rlcourse.strength`).

The training loop that makes the network is :mod:`rlcourse.alphazero`.
"""

from __future__ import annotations

from dataclasses import asdict, is_dataclass

import numpy as np
import torch

from rlcourse.errors import ConfigError
from rlcourse.games import Game, opening_position, random_openings
from rlcourse.games.base import State
from rlcourse.mcts import MCTS, terminal_value
from rlcourse.nets import PolicyValueNet, denormals_flushed
from rlcourse.validation import check_non_negative, check_positive_finite

__all__ = ["predict", "one_ply_tactics", "search_batch", "play_games", "self_play_chunk", "argmax_moves",
           "AlphaZeroPlayer"]


@torch.no_grad()
def predict(net: PolicyValueNet, game: Game, states: list[State]) -> tuple[np.ndarray, np.ndarray]:
    """Priors over legal moves ``(B, n_actions)`` and values to the mover ``(B,)``, in one forward pass.

    Denormal floats are flushed to zero during the forward pass, and the thread's mode is restored after it
    (see :func:`rlcourse.nets.denormals_flushed`).
    """
    planes = torch.as_tensor(np.stack([game.canonical(s) for s in states]))
    mask = torch.as_tensor(np.stack([game.legal_mask(s) for s in states]))
    with denormals_flushed():
        logits, values = net(planes)
        priors = torch.softmax(logits.masked_fill(~mask, -torch.inf), dim=-1)
    return priors.numpy(), values.numpy()



def outcome_for(winner: int, player: int) -> float:
    """The final outcome z from ``player``'s view."""
    return 0.0 if winner == 0 else (1.0 if winner == player else -1.0)



def one_ply_tactics(game: Game, state: State, win_in_one: bool = True,
                    block_in_one: bool = True) -> tuple[list[int] | None, float | None]:
    r"""What one ply of look-ahead proves about a position whose game goes on: ``(moves, value)``, where
    ``moves`` are the only moves worth searching (None: every legal move) and ``value`` is the exact value to
    the mover (None: unknown, ask the network).

    These are the *decisive* and *anti-decisive* moves of Teytaud and Teytaud (2010):

    - with ``win_in_one``, a mover who can win at once plays a winning move: ``(wins, +1)``;
    - with ``block_in_one``, a mover facing one threat (a move that would win at once for the
      opponent) must play there, since every other move loses at the next ply: ``([threat], None)``;
      facing two or more, it blocks one and loses to another: ``(None, -1)``.

    Both facts are exact, so a search that uses them never misses a win or a block in one, and never
    spends simulations on the moves that lose at once.

    >>> from rlcourse.games import TicTacToe, opening_position
    >>> game = TicTacToe()
    >>> # X threatens 2: O must block it
    >>> one_ply_tactics(game, opening_position(game, (0, 3, 1)))
    ([2], None)
    >>> # X to move: O threatens 6 only
    >>> one_ply_tactics(game, opening_position(game, (0, 4, 8, 2)))
    ([6], None)
    >>> # X threatens 3 and 7: O is lost
    >>> one_ply_tactics(game, opening_position(game, (0, 4, 8, 2, 6)))
    (None, -1.0)
    >>> # X wins at 2 (before blocking 5)
    >>> one_ply_tactics(game, opening_position(game, (0, 3, 1, 4)))
    ([2], 1.0)
    """
    if win_in_one and (wins := game.winning_actions(state)):
        return wins, 1.0
    if block_in_one:
        threats = game.winning_actions(state, -state.player)
        if len(threats) == 1:
            return threats, None
        if len(threats) > 1:
            return None, -1.0
    return None, None



@denormals_flushed()
def search_batch(net: PolicyValueNet, game: Game, states: list[State], simulations: int, rng: np.random.Generator,
                 c_puct: float = 1.5, dirichlet_alpha: float | None = None, noise_weight: float = 0.25,
                 win_in_one: bool = False, block_in_one: bool = False) -> tuple[np.ndarray, np.ndarray]:
    r"""PUCT searches from every position of ``states`` at once: the root visit counts ``(B, n_actions)`` and the
    root values ``(B,)``, the search's estimate of the outcome for the player to move,
    :math:`\hat q = \sum_a N(a) Q(a) / \sum_a N(a)`.

    Simulation ``k`` of every search runs before simulation ``k + 1`` of any: the leaves
    that the ``B`` searches reach are evaluated by the network in one forward pass, so a
    batch of searches costs ``simulations`` forward passes, not ``B * simulations``.

    ``win_in_one`` and ``block_in_one`` turn on :func:`one_ply_tactics` at the root and at
    every leaf: a node gets children only for the moves it allows, and a leaf whose value
    it proves is valued exactly, without the network.

    The searches' arithmetic flushes denormal floats to zero, as :func:`predict` does, and
    restores the thread's mode on return.
    """
    searches = [MCTS(game, None, simulations, c_puct, "puct", dirichlet_alpha, noise_weight, rng) for _ in states]
    tactics = win_in_one or block_in_one
    priors, _ = predict(net, game, states)
    for search, state, p in zip(searches, states, priors):
        search.start(state, p, one_ply_tactics(game, state, win_in_one, block_in_one)[0] if tactics else None)
    for _ in range(simulations):
        paths = [search.select_leaf() for search in searches]
        pending = []
        for search, path in zip(searches, paths):
            leaf = path[-1].state
            if leaf.winner is not None:  # a finished game: its exact value, no network
                search.expand_and_backup(path, None, terminal_value(leaf))
                continue
            moves, value = one_ply_tactics(game, leaf, win_in_one, block_in_one) if tactics else (None, None)
            if value is not None:  # proved by one ply: exact too, and uniform priors over the moves allowed
                uniform = np.zeros(game.n_actions)
                uniform[game.legal_actions(leaf) if moves is None else moves] = 1.0
                search.expand_and_backup(path, uniform / uniform.sum(), value, moves)
            else:
                pending.append((search, path, moves))
        if pending:
            priors, values = predict(net, game, [path[-1].state for _, path, _ in pending])
            for (search, path, moves), p, v in zip(pending, priors, values):
                search.expand_and_backup(path, p, float(v), moves)
    if not searches:
        return np.zeros((0, game.n_actions)), np.zeros(0)
    counts = np.stack([search.visit_counts() for search in searches])
    q = np.array([sum(c.value_sum for c in search.root.children.values()) for search in searches]) / counts.sum(1)
    return counts, q



def play_games(game: Game, nets: dict[int, PolicyValueNet], n_games: int, simulations: int, rng: np.random.Generator,
               c_puct: float = 1.5, dirichlet_alpha: float | None = None, noise_weight: float = 0.25,
               temperature_moves: int = 0, first: list[int] | None = None, record: bool = False,
               win_in_one: bool = False, openings: list[tuple[int, ...]] | None = None, block_in_one: bool = False):
    """Play ``n_games`` games at once, every move chosen by a PUCT search, leaves evaluated in batches.

    ``nets`` maps a player (+1 moves first, -1 second) to the network searching for it,
    or to any player object with ``act(game, state, rng)`` (e.g. alpha-beta), which then
    moves without a network search; ``first[i]`` (default all +1) says which key's player
    opens game ``i``, so an arena can alternate. ``openings[i]`` (default none) are moves
    played before game ``i`` starts, as in :func:`rlcourse.arena.match_schedule` (they are
    not recorded, and count towards ``temperature_moves``). ``win_in_one`` and
    ``block_in_one`` are :func:`search_batch`'s. Returns the winners (+1/-1/0: which key won) and, if ``record``,
    the training examples ``(planes, pi, z, q)`` as arrays: each position (with its
    symmetries), the root's visit distribution, the final outcome and the root value, both
    for the mover there.
    """
    first = first or [1] * n_games
    if openings is not None and len(openings) != n_games:
        raise ConfigError(f"play_games needs one opening per game: {n_games} games, {len(openings)} openings")
    states = [opening_position(game, openings[i] if openings else ()) for i in range(n_games)]
    colour = list(first)  # the network (key of nets) that plays X in game i
    history: list[list[tuple[np.ndarray, np.ndarray, int, float]]] = [[] for _ in range(n_games)]
    while True:
        active = [i for i, s in enumerate(states) if s.winner is None]
        if not active:
            break
        owner = {i: nets[colour[i] * states[i].player] for i in active}  # who moves in game i
        for i in [i for i in active if not isinstance(owner[i], PolicyValueNet)]:  # a player without a network
            states[i] = game.next_state(states[i], owner[i].act(game, states[i], rng))
            del owner[i]
        for net in {id(n): n for n in owner.values()}.values():
            games_here = [i for i in owner if owner[i] is net]
            all_counts, root_q = search_batch(net, game, [states[i] for i in games_here], simulations, rng, c_puct,
                                              dirichlet_alpha, noise_weight, win_in_one, block_in_one)
            for i, counts, q in zip(games_here, all_counts, root_q):
                if states[i].moves < temperature_moves:
                    action = int(rng.choice(game.n_actions, p=counts / counts.sum()))
                else:
                    best = np.flatnonzero(counts == counts.max())
                    action = int(best[0] if len(best) == 1 else rng.choice(best))
                if record:
                    history[i].append((game.canonical(states[i]), counts / counts.sum(), states[i].player, q))
                states[i] = game.next_state(states[i], action)
    winners = [s.winner * c for s, c in zip(states, colour)]  # +1: the network keyed +1 won
    if not record:
        return winners, None
    planes, pis, zs, qs = [], [], [], []
    for i, moves in enumerate(history):
        for board, pi, player, q in moves:
            for b, p in game.symmetries(board, pi):
                planes.append(b)
                pis.append(p)
                zs.append(outcome_for(states[i].winner, player))
                qs.append(q)
    return winners, (np.array(planes, dtype=np.float32), np.array(pis, dtype=np.float32),
                     np.array(zs, dtype=np.float32), np.array(qs, dtype=np.float32))


def self_play_chunk(game: Game, net: PolicyValueNet, n_games: int, play: dict, seed: int):
    """One chunk of self-play games, played as one batch from its own seed: the training examples
    ``(planes, pi, z, q)`` of :func:`play_games`. ``play`` holds the config's search settings (``simulations``,
    ``c_puct``, ``dirichlet_alpha``, ``noise_weight``, ``temperature_moves``, ``win_in_one``, ``block_in_one``,
    ``opening_plies``).

    Runs on one thread, in a worker process, a Ray actor or the calling process alike, so that a chunk gives
    the same numbers wherever it runs: the unit of work of every backend (:mod:`rlcourse.backends`).
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        net.eval()
        rng = np.random.default_rng(seed)
        openings = None
        if play["opening_plies"]:  # game i opens with k_i ~ U{0, ..., opening_plies} uniformly random moves
            openings = [random_openings(game, 1, k, rng)[0] if k else ()
                        for k in rng.integers(play["opening_plies"] + 1, size=n_games)]
        _, examples = play_games(game, {1: net, -1: net}, n_games, play["simulations"], rng, play["c_puct"],
                                 play["dirichlet_alpha"], play["noise_weight"], play["temperature_moves"],
                                 record=True, win_in_one=play["win_in_one"], openings=openings,
                                 block_in_one=play["block_in_one"])
    finally:
        torch.set_num_threads(threads)
    return examples


def argmax_moves(scores: np.ndarray, legal: np.ndarray) -> list[int]:
    """Every legal move with the highest score (``scores``, ``legal``: ``(n_actions,)``), the moves a player that
    breaks ties at random may play."""
    masked = np.where(legal, scores, -np.inf)
    return [int(a) for a in np.flatnonzero(masked == masked.max())]


class AlphaZeroPlayer:
    """Plays the most visited move of a PUCT search guided by a network (no noise): for the arena.

    ``simulations=0`` plays the network alone: the move its policy head likes best, with
    no search. ``win_in_one`` and ``block_in_one`` are :func:`search_batch`'s one-ply
    tactics; :meth:`as_trained` sets them as a run's config did.
    """

    def __init__(self, net: PolicyValueNet, simulations: int = 64, c_puct: float = 1.5, name: str = "alphazero",
                 win_in_one: bool = False, block_in_one: bool = False):
        simulations = check_non_negative("simulations", simulations)  # 0: the network alone
        c_puct = check_positive_finite("c_puct", c_puct)
        self.net, self.simulations, self.c_puct, self.name = net.eval(), simulations, c_puct, name
        self.win_in_one, self.block_in_one = win_in_one, block_in_one

    @classmethod
    def as_trained(cls, net: PolicyValueNet, config: object | None, simulations: int = 64,
                   name: str = "alphazero") -> AlphaZeroPlayer:
        """The player that searches as the run of ``config`` (a :class:`rlcourse.alphazero.Config`, or the dict a
        checkpoint records; None for none) did in self-play: the same one-ply tactics, and its ``c_puct``."""
        record = asdict(config) if is_dataclass(config) else dict(config or {})
        return cls(net, simulations, record.get("c_puct", 1.5), name, bool(record.get("win_in_one", False)),
                   bool(record.get("block_in_one", False)))

    def scores(self, game: Game, states: list[State], rng: np.random.Generator) -> np.ndarray:
        """What the player maximizes in each position, ``(B, n_actions)``: the root visit counts of its searches,
        run together (or the priors, with no search)."""
        if self.simulations == 0:
            return predict(self.net, game, states)[0]
        return search_batch(self.net, game, states, self.simulations, rng, self.c_puct, win_in_one=self.win_in_one,
                            block_in_one=self.block_in_one)[0]

    def moves(self, game: Game, states: list[State], seed: int = 0) -> list[list[int]]:
        """For each position, every move the player may play there (ties are broken at random): the form
        :func:`rlcourse.strength.exhaustive_check` asks for."""
        scores = self.scores(game, states, np.random.default_rng(seed))
        return [argmax_moves(row, game.legal_mask(s)) for row, s in zip(scores, states)]

    def act_batch(self, game: Game, states: list[State], rng: np.random.Generator) -> list[int]:
        """The move in each of ``states``, the searches run side by side (the same moves as ``act`` one by one,
        with the leaves evaluated in batches)."""
        actions = []
        for s, row in zip(states, self.scores(game, states, rng)):
            row = np.where(game.legal_mask(s), row, -np.inf)
            best = np.flatnonzero(row == row.max())
            actions.append(int(best[0] if len(best) == 1 else rng.choice(best)))
        return actions

    def act(self, game: Game, state: State, rng: np.random.Generator) -> int:
        return self.act_batch(game, [state], rng)[0]


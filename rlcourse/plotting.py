"""Figures: learning curves, bands across seeds, and animations of an agent.

This module imports matplotlib; the rest of the package does not. Every
function draws on an ``ax`` you pass (so a chapter can lay out its own
figures) or returns a :class:`matplotlib.figure.Figure` made without pyplot
(so the command line never needs a display).
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from rlcourse.errors import ConfigError
from rlcourse.files import write_atomic

__all__ = ["smooth", "plot_learning_curve", "plot_median_band", "sweep_figure", "learning_curve_figure", "record_episode_gif",
           "board_image", "record_game_gif", "draw_search_tree"]


def smooth(y: Sequence[float], window: int = 10) -> np.ndarray:
    """Trailing moving average over ``window`` points (shorter at the start), same length as ``y``.

    >>> smooth([0, 2, 4, 6], window=2)
    array([0., 1., 3., 5.])
    """
    y = np.asarray(y, dtype=np.float64)
    cumsum = np.concatenate([[0.0], np.cumsum(y)])
    idx = np.arange(1, len(y) + 1)
    lo = np.maximum(idx - window, 0)
    return (cumsum[idx] - cumsum[lo]) / (idx - lo)


def plot_learning_curve(ax: Axes, result, label: str | None = None, color: str | None = None,
                        threshold: float | None = None, x: str = "episode") -> Axes:
    """Training returns (faint), their moving average, and the protocol's evaluations (dots).

    ``x="episode"`` plots against training episodes (REINFORCE); ``x="env_steps"``
    against env steps, for results that record ``episode_steps`` (A2C, PPO).
    """
    if x == "episode":
        xs = np.arange(1, len(result.episode_returns) + 1)
        eval_x = [e["episode"] for e in result.evaluations]
    elif x == "env_steps":
        xs = np.asarray(result.episode_steps)
        eval_x = [e["env_steps"] for e in result.evaluations]
    else:
        raise ConfigError(f"x must be 'episode' or 'env_steps', got {x!r}")
    (line,) = ax.plot(xs, smooth(result.episode_returns), color=color, label=label or "training (moving avg.)")
    ax.plot(xs, result.episode_returns, color=line.get_color(), alpha=0.2, lw=0.8)
    if result.evaluations:
        ax.plot(eval_x, [e["mean"] for e in result.evaluations], "o", ms=3, color=line.get_color(),
                label=None if label else "evaluation (20 episodes)")
    if threshold is not None:
        ax.axhline(threshold, color="grey", ls="--", lw=1, label=f"solved ({threshold:g})")
    ax.set_xlabel("episode" if x == "episode" else "env steps")
    ax.set_ylabel("return")
    return ax


def plot_median_band(ax: Axes, curves: np.ndarray, x: Sequence[float] | None = None, label: str | None = None,
                     color: str | None = None, quantiles: tuple[float, float] = (0.25, 0.75)) -> Axes:
    """Median across seeds of ``curves`` (shape ``(n_seeds, T)``) with a band between two quantiles; a NaN (a
    seed with no value at that point yet) is left out of its column."""
    curves = np.asarray(curves, dtype=np.float64)
    x = np.arange(1, curves.shape[1] + 1) if x is None else np.asarray(x)
    lo, hi = np.nanquantile(curves, quantiles, axis=0)
    (line,) = ax.plot(x, np.nanmedian(curves, axis=0), color=color, label=label)
    ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.25, lw=0)
    return ax


def sweep_figure(evaluations: dict[str, list[tuple[Sequence[float], Sequence[float]]]], threshold: float | None = None,
                 quantiles: tuple[float, float] = (0.25, 0.75), points: int = 200,
                 until: float | None = None) -> Figure:
    """A sweep's learning curves: for each name (a setting or a variant) of ``evaluations``, in order, the median
    across its runs of the evaluation return against env steps, with a band between two ``quantiles``
    (:func:`plot_median_band`).

    ``evaluations`` maps a name to its runs' evaluation curves, each a pair ``(env_steps, mean)`` of arrays of
    the same length. Each curve is interpolated on ``points`` env steps from 0 to ``until`` (by default the
    last evaluation of any run); past its own last evaluation a run keeps its last value (a run stopped once solved stays solved), and
    before its first it has none, so a band starts at the first evaluation of any of its runs. A name without
    a curve draws nothing; ``threshold`` is a dashed line.

    >>> curves = {"lr=0.01": [([10, 20], [9.0, 30.0]), ([10], [12.0])]}
    >>> fig = sweep_figure(curves, threshold=475)
    >>> [line.get_label() for line in fig.axes[0].get_lines()][:1]
    ['lr=0.01']
    """
    fig = Figure(figsize=(6.5, 3.5), layout="constrained")
    ax = fig.add_subplot()
    runs = {name: [(np.asarray(steps, dtype=np.float64), np.asarray(mean, dtype=np.float64))
                   for steps, mean in curves if len(steps)] for name, curves in evaluations.items()}
    if until is None:
        until = max((steps[-1] for curves in runs.values() for steps, _ in curves), default=1)
    grid = np.linspace(0, until, points)
    drawn = False
    for name, curves in runs.items():
        if not curves:
            continue
        on_grid = np.array([np.interp(grid, steps, mean, left=np.nan) for steps, mean in curves])
        seen = ~np.all(np.isnan(on_grid), axis=0)  # from the first evaluation of any run on
        plot_median_band(ax, on_grid[:, seen], x=grid[seen], label=name, quantiles=quantiles)
        drawn = True
    if threshold is not None:
        ax.axhline(threshold, color="grey", ls="--", lw=1)
    ax.set(xlabel="env steps", ylabel="evaluation return")
    if drawn:
        ax.legend(fontsize=8, loc="lower right")
    return fig


def learning_curve_figure(result, title: str = "", threshold: float | None = None, x: str = "episode") -> Figure:
    """A stand-alone figure of :func:`plot_learning_curve`, e.g. to save as PNG."""
    fig = Figure(figsize=(6, 3.5), layout="constrained")
    ax = fig.add_subplot()
    plot_learning_curve(ax, result, threshold=threshold, x=x)
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=8)
    return fig


def record_episode_gif(env_id: str, act: Callable[[np.ndarray], int], path, seed: int = 0, max_steps: int = 500,
                       every: int = 2, fps: int = 25, width: int = 300) -> dict:
    """Play one episode with ``act`` (an observation to an action), and save every ``every``-th frame as a GIF.

    Returns ``{"return": ..., "steps": ..., "frames": ...}`` for the recorded episode.
    """
    import os

    from PIL import Image

    from rlcourse.envs import make_env

    # Gymnasium draws frames with pygame on off-screen surfaces: it needs neither a
    # window nor sound, and SDL complains on machines with no display or sound
    # server. Defaults only: a value you set yourself wins.
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    env = make_env(env_id, seed=seed, render_mode="rgb_array")
    obs, _ = env.reset()
    frames, total, steps, done = [], 0.0, 0, False
    while not done and steps < max_steps:
        if steps % every == 0:
            frames.append(env.render())
        obs, reward, terminated, truncated, _ = env.step(act(obs))
        total += float(reward)
        steps += 1
        done = terminated or truncated
    frames.append(env.render())
    env.close()
    images = [Image.fromarray(f) for f in frames]
    height = round(images[0].height * width / images[0].width)
    images = [im.resize((width, height)).convert("P", palette=Image.Palette.ADAPTIVE, colors=32) for im in images]
    _write_gif(path, images, duration=round(1000 / fps))
    return {"return": total, "steps": steps, "frames": len(images)}


def board_image(game, state, cell: int = 48):
    """A PIL image of a board position: Connect Four's blue frame with red (first player) and yellow discs,
    or a tic-tac-toe grid with X (first player) and O. The last stone is not marked."""
    from PIL import Image, ImageDraw

    rows, cols = state.board.shape
    image = Image.new("RGB", (cols * cell, rows * cell), "white")
    draw = ImageDraw.Draw(image)
    pad = max(cell // 8, 2)
    if game.name == "connect4":
        draw.rectangle([0, 0, cols * cell, rows * cell], fill=(30, 80, 200))
        colours = {1: (220, 40, 40), -1: (245, 205, 40), 0: (255, 255, 255)}
        for r in range(rows):
            for c in range(cols):
                box = [c * cell + pad, r * cell + pad, (c + 1) * cell - pad, (r + 1) * cell - pad]
                draw.ellipse(box, fill=colours[int(state.board[r, c])])
        return image
    width = max(cell // 16, 2)
    for k in range(1, rows):
        draw.line([0, k * cell, cols * cell, k * cell], fill="black", width=width)
    for k in range(1, cols):
        draw.line([k * cell, 0, k * cell, rows * cell], fill="black", width=width)
    for r in range(rows):
        for c in range(cols):
            x0, y0, x1, y1 = c * cell + 2 * pad, r * cell + 2 * pad, (c + 1) * cell - 2 * pad, (r + 1) * cell - 2 * pad
            if state.board[r, c] == 1:
                draw.line([x0, y0, x1, y1], fill=(200, 30, 30), width=2 * width)
                draw.line([x0, y1, x1, y0], fill=(200, 30, 30), width=2 * width)
            elif state.board[r, c] == -1:
                draw.ellipse([x0, y0, x1, y1], outline=(30, 60, 200), width=2 * width)
    return image


def record_game_gif(game, states: Sequence, path, cell: int = 48, seconds_per_move: float = 0.6,
                    hold_end: float = 2.0) -> pathlib.Path:
    """Save the positions ``states`` of one game (initial position first) as an animated GIF; the final
    position stays on screen for ``hold_end`` seconds."""
    images = [board_image(game, s, cell).convert("P", palette=0, colors=16) for s in states]
    durations = [round(1000 * seconds_per_move)] * (len(images) - 1) + [round(1000 * hold_end)]
    return _write_gif(path, images, duration=durations)


def _write_gif(path, images: list, duration) -> pathlib.Path:
    """Save ``images`` as a looping animated GIF at ``path``, atomically (:func:`rlcourse.files.write_atomic`)."""
    import io

    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0)
    return write_atomic(path, buffer.getvalue())


def draw_search_tree(ax: Axes, root, max_depth: int = 2, min_visits: int = 1, label=None) -> Axes:
    """Draw an MCTS tree (``root``: a :class:`rlcourse.mcts.Node`) down to ``max_depth``, children with at least
    ``min_visits`` visits. Each node shows its visit count N; each edge its move and mean value Q (from the view
    of the player who made the move). ``label(action) -> str`` names the moves (default: the action number)."""
    label = label or str
    positions, edges, texts = {}, [], []
    next_x = [0.0]

    def place(node, depth, key):  # leaves left to right; a parent centred over its children (iterative)
        stack = [(node, depth, key, False)]
        while stack:
            n, d, k, done = stack.pop()
            kids = [] if d == max_depth or not n.children else [
                (a, c) for a, c in sorted(n.children.items()) if c.visits >= min_visits]
            if not kids:
                positions[k] = (next_x[0], -d)
                next_x[0] += 1.0
            elif done:
                xs = [positions[k + (a,)][0] for a, _ in kids]
                positions[k] = ((min(xs) + max(xs)) / 2, -d)
            else:
                stack.append((n, d, k, True))
                for a, c in reversed(kids):
                    edges.append((k, k + (a,), a, c))
                    stack.append((c, d + 1, k + (a,), False))

    place(root, 0, ())
    nodes = {(): root}
    for parent, child, _, node in edges:
        nodes[child] = node
    for parent, child, a, node in edges:
        (x0, y0), (x1, y1) = positions[parent], positions[child]
        ax.plot([x0, x1], [y0, y1], color="0.6", lw=0.8 + 2.5 * node.visits / max(root.visits, 1), zorder=1)
        ax.text(x1, y1 + 0.38, f"{label(a)}\nQ={node.q:+.2f}", fontsize=6, ha="center",
                va="center", bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85), zorder=3)
    for key, (x, y) in positions.items():
        ax.scatter([x], [y], s=260, color="tab:blue" if len(key) % 2 == 0 else "tab:orange", zorder=2)
        ax.text(x, y, str(nodes[key].visits), fontsize=7, ha="center", va="center", color="white", zorder=4)
    ax.set_axis_off()
    ax.margins(0.05, 0.15)
    return ax

"""Board images, game animations and the search-tree drawing."""

import numpy as np
from matplotlib.figure import Figure
from PIL import Image

from rlcourse.games import ConnectFour, TicTacToe
from rlcourse.mcts import MCTS, RandomPlayouts
from rlcourse.plotting import board_image, draw_search_tree, record_game_gif


def play(game, moves):
    states = [game.initial_state()]
    for a in moves:
        states.append(game.next_state(states[-1], a))
    return states


def test_connect_four_board_colours_each_disc():
    game = ConnectFour()
    final = play(game, [3, 3])[-1]  # red at the bottom of column 3, yellow on top of it
    image = board_image(game, final, cell=40)
    assert image.size == (7 * 40, 6 * 40)
    assert image.getpixel((3 * 40 + 20, 5 * 40 + 20)) == (220, 40, 40)  # the first player's disc
    assert image.getpixel((3 * 40 + 20, 4 * 40 + 20)) == (245, 205, 40)  # the second player's
    assert image.getpixel((0 * 40 + 20, 0 * 40 + 20)) == (255, 255, 255)  # an empty cell
    assert image.getpixel((1, 1)) == (30, 80, 200)  # the frame


def test_tictactoe_board_draws_a_grid():
    image = board_image(TicTacToe(), TicTacToe().initial_state(), cell=30)
    assert image.size == (90, 90)
    assert image.getpixel((30, 15)) == (0, 0, 0) and image.getpixel((15, 15)) == (255, 255, 255)


def test_game_gif_has_a_frame_per_position_and_holds_the_end(tmp_path):
    game = ConnectFour()
    states = play(game, [0, 1, 0, 1, 0, 1, 0])  # red wins in column 0
    path = record_game_gif(game, states, tmp_path / "game.gif", seconds_per_move=0.5, hold_end=2.0)
    with Image.open(path) as gif:
        assert gif.n_frames == len(states)
        gif.seek(len(states) - 1)
        assert gif.info["duration"] == 2000


def test_search_tree_shows_every_node_down_to_the_depth():
    game = TicTacToe()
    search = MCTS(game, RandomPlayouts(game), n_simulations=12, rng=np.random.default_rng(0))
    search.search(game.initial_state())
    ax = Figure().add_subplot()
    draw_search_tree(ax, search.root, max_depth=1)
    visited = [c for c in search.root.children.values() if c.visits >= 1]
    assert len(ax.collections) == 1 + len(visited)  # one marker per node: the root and its visited children
    labels = [t.get_text() for t in ax.texts]
    assert str(search.root.visits) in labels
    assert sum(label.startswith(tuple(str(a) for a in range(9))) and "Q=" in label for label in labels) == len(visited)

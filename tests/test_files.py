import csv
import os
import stat

import pytest

from rlcourse import files


def test_write_atomic_replaces_the_contents_and_leaves_no_temporary_file(tmp_path):
    path = tmp_path / "record.json"
    path.write_text("old", encoding="utf-8")
    assert files.write_atomic(path, "new é") == path
    assert path.read_bytes() == "new é".encode("utf-8")
    files.write_atomic(path, b"\x00bytes")
    assert path.read_bytes() == b"\x00bytes"
    assert [p.name for p in tmp_path.iterdir()] == ["record.json"]


def test_a_failed_write_keeps_the_old_file_and_removes_the_temporary_one(tmp_path, monkeypatch):
    path = tmp_path / "record.json"
    path.write_text("good", encoding="utf-8")
    written = []

    def broken_fsync(fd):
        written.append(sorted(p.name for p in tmp_path.iterdir()))  # the temporary file, in the same folder
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", broken_fsync)
    with pytest.raises(OSError, match="disk full"):
        files.write_atomic(path, "half")
    assert len(written) == 1 and len(written[0]) == 2 and written[0][0].startswith(".record.json.")
    assert path.read_text(encoding="utf-8") == "good"
    assert [p.name for p in tmp_path.iterdir()] == ["record.json"]


def test_an_interrupted_rename_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "record.json"
    path.write_text("good", encoding="utf-8")

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        files.write_atomic(path, "new")
    assert path.read_text(encoding="utf-8") == "good"
    assert [p.name for p in tmp_path.iterdir()] == ["record.json"]


def test_the_file_and_then_its_folder_are_flushed_to_disk(tmp_path, monkeypatch):
    path = tmp_path / "record.json"
    flushed = []
    real_fsync = os.fsync

    def fsync(fd):
        flushed.append(stat.S_ISDIR(os.fstat(fd).st_mode))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    files.write_atomic(path, "new")
    assert flushed == [False, True]


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_a_file_gets_the_permissions_of_the_umask_not_0600(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        path = files.write_atomic(tmp_path / "record.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == mode


def test_write_csv_writes_a_header_and_the_rows_or_only_the_header(tmp_path):
    path = files.write_csv(tmp_path / "curve.csv", [{"episode": 1, "return": 9.5}, {"episode": 2, "return": 10}],
                           ["unused"])
    with open(path, newline="") as f:
        assert list(csv.reader(f)) == [["episode", "return"], ["1", "9.5"], ["2", "10"]]
    assert path.read_bytes().count(b"\r\n") == 3  # the csv module's own line ends, untranslated
    empty = files.write_csv(tmp_path / "empty.csv", [], ["env_steps", "mean"])
    assert empty.read_bytes() == b"env_steps,mean\r\n"


def test_write_rows_writes_a_header_and_sequences(tmp_path):
    path = files.write_rows(tmp_path / "curves.csv", [[0, 1, 110, 1], [0, 2, 95, 0]], ["seed", "episode", "steps", "r"])
    assert path.read_bytes() == b"seed,episode,steps,r\r\n0,1,110,1\r\n0,2,95,0\r\n"


def test_a_figure_is_saved_atomically_and_a_failed_drawing_keeps_the_old_file(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    figure = Figure(figsize=(1, 1))
    figure.add_subplot().plot([0, 1])
    path = files.write_figure(tmp_path / "curve.png", figure, dpi=20)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert files.write_figure(tmp_path / "curve.svg", figure).read_text(encoding="utf-8").lstrip().startswith("<?xml")
    good = path.read_bytes()

    def broken(*args, **kwargs):
        raise RuntimeError("renderer failed")

    monkeypatch.setattr(figure, "savefig", broken)
    with pytest.raises(RuntimeError, match="renderer failed"):
        files.write_figure(path, figure)
    assert path.read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curve.png", "curve.svg"]


def test_an_animation_interrupted_in_its_rename_keeps_the_old_file(tmp_path, monkeypatch):
    from rlcourse.games import make_game
    from rlcourse.plotting import record_game_gif

    game = make_game("tictactoe")
    states = [game.initial_state()]
    states.append(game.next_state(states[0], 4))
    path = record_game_gif(game, states, tmp_path / "game.gif", cell=8)
    assert path.read_bytes()[:6] == b"GIF89a"
    good = path.read_bytes()

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        record_game_gif(game, states[:1], path, cell=8)
    assert path.read_bytes() == good and [p.name for p in tmp_path.iterdir()] == ["game.gif"]


def test_the_package_writes_files_only_through_rlcourse_files():
    """Every file the package writes goes through write_atomic: no write_text, write_bytes, savefig to a path,
    PIL's save to a path or open(..., "w") anywhere else (a planted one is caught: see the pattern's own test)."""
    import pathlib
    import re

    pattern = re.compile(r"\.write_text\(|\.write_bytes\(|\.savefig\((?!buffer)|\.save\((?!buffer)[^)]*save_all|"
                         r"open\([^)]*[\"'][wax]b?[\"']")
    assert pattern.search('fig.savefig(out / "a.png")') and pattern.search('open(path, "w")')
    assert not pattern.search('figure.savefig(buffer, format="png")')
    package = pathlib.Path(files.__file__).parent
    offenders = [f"{path.relative_to(package)}:{number}: {line.strip()}"
                 for path in sorted(package.rglob("*.py")) if path.name != "files.py"
                 for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1)
                 if pattern.search(line)]
    assert offenders == []

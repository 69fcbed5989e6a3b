"""Writing a file atomically: all of the new contents or none of them.

:func:`write_atomic` writes the files that a crash must not leave half written:
checkpoints, a run's curves and a sweep's tables (through :func:`write_csv`), the
record that marks a sweep's run as finished, the sweep's summary, figures (through
:func:`write_figure`) and animations. The new
contents go

* to a temporary file in the same folder as the target (so the rename below stays
  on one file system and is atomic),
* flushed and ``fsync``-ed to disk,
* given the permissions of the umask, as ``open()`` would (not a temporary
  file's 0600),
* renamed over the target, then the folder itself flushed (where the system
  allows opening a folder), so the rename survives a crash too.

A crash or an error at any point leaves the old file, if there was one, and no
temporary file.

>>> import tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / "record.json"
>>> _ = write_atomic(path, '{"solved": true}')
>>> path.read_text(encoding="utf-8"), [p.name for p in path.parent.iterdir()]
('{"solved": true}', ['record.json'])
"""

from __future__ import annotations

import csv
import io
import os
import pathlib
import tempfile

__all__ = ["write_atomic", "write_csv", "write_rows", "write_figure"]


def _fsync_folder(folder: pathlib.Path) -> None:
    """Flush a folder's entries (a rename) to disk, where the system allows opening a folder."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_atomic(path, data: bytes | str) -> pathlib.Path:
    """Replace the contents of ``path`` with ``data`` (text is written as UTF-8), atomically; returns the path.

    The folder must exist. On any error (a full disk, Ctrl-C) the old file is left as it
    was, the temporary file is removed, and the error is raised.
    """
    path = pathlib.Path(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as open() would make it, not mkstemp's 0600
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _fsync_folder(path.parent)
    return path


def write_csv(path, rows: list[dict], fieldnames: list[str]) -> pathlib.Path:
    """Write ``rows`` as a CSV file with a header, atomically (:func:`write_atomic`); returns the path.

    The columns are the keys of the first row, or ``fieldnames`` if there are no rows.
    """
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=list(rows[0]) if rows else fieldnames)
    writer.writeheader()
    writer.writerows(rows)
    return write_atomic(path, text.getvalue())


def write_rows(path, rows, header: list[str]) -> pathlib.Path:
    """Write ``rows`` (sequences of values) as a CSV file under ``header``, atomically; returns the path."""
    text = io.StringIO(newline="")
    writer = csv.writer(text)
    writer.writerow(header)
    writer.writerows(rows)
    return write_atomic(path, text.getvalue())


def write_figure(path, figure, **savefig) -> pathlib.Path:
    """Save a Matplotlib ``figure`` (``savefig``'s keywords, such as ``dpi``) to ``path``, atomically; the format
    is the file's suffix (``.png``, ``.svg``, ``.pdf``). Returns the path.

    The image is drawn in memory first, so an error while drawing leaves the old file as it was.
    """
    path = pathlib.Path(path)
    buffer = io.BytesIO()
    figure.savefig(buffer, format=path.suffix.lstrip(".") or "png", **savefig)
    return write_atomic(path, buffer.getvalue())

"""An output directory written atomically (a run directory, a sweep's, a leaderboard's, a
tuning's): filled in a hidden sibling and renamed into place only when complete, replacing only an
earlier output of ours.

On any failure (including Ctrl-C) the temporary directory is removed and nothing at the output
path changes, so a directory that exists always is a complete output. Below every layer that
writes one (``uvdp_mj.studies.sweep``, ``uvdp_mj.interfaces.output``)."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

from uvdp_mj.core.errors import UvdpInputError


def _rmtree(path: Path) -> None:
    with suppress(FileNotFoundError):
        shutil.rmtree(path)


def check_replaceable(out_dir: Path, marker: str) -> None:
    """An existing ``out_dir`` may be replaced only if it is empty or an earlier output of ours
    (it holds ``marker``): ``--out .`` or ``--out ~`` must never delete a user's files."""
    out_dir = Path(out_dir)
    if out_dir.exists() and (
        not out_dir.is_dir() or (any(out_dir.iterdir()) and not (out_dir / marker).exists())
    ):
        raise UvdpInputError(
            f"{out_dir}: --out: exists and is not an earlier uvdp output (no {marker}); "
            "choose another directory or remove it"
        )


def swap_in(tmp: Path, out_dir: Path, marker: str) -> None:
    """Rename the finished ``tmp`` to ``out_dir``; an earlier output is moved aside only now and
    restored if the swap fails."""
    check_replaceable(out_dir, marker)
    if out_dir.exists():
        old = out_dir.parent / f".{out_dir.name}.old-{os.getpid()}"
        _rmtree(old)
        out_dir.rename(old)
        try:
            tmp.rename(out_dir)
        except BaseException:
            old.rename(out_dir)
            raise
        _rmtree(old)
    else:
        tmp.rename(out_dir)


@contextmanager
def staged_dir(out_dir: str | Path, marker: str) -> Iterator[Path]:
    """Write an output directory atomically: yields a hidden sibling ``.<name>.tmp-<pid>`` to
    fill; on success it replaces ``out_dir`` (only an earlier output holding ``marker``), on any
    failure it is removed and ``out_dir`` is untouched."""
    out_dir = Path(out_dir).resolve()
    check_replaceable(out_dir, marker)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_dir.parent / f".{out_dir.name}.tmp-{os.getpid()}"
    _rmtree(tmp)
    tmp.mkdir()
    try:
        yield tmp
        swap_in(tmp, out_dir, marker)
    except BaseException:
        _rmtree(tmp)
        raise

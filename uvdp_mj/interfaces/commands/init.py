"""``uvdp init``: the shipped example scenarios, copied into a new folder."""

from __future__ import annotations

from pathlib import Path

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces.commands import common

NAME = "init"


def register(sub) -> None:
    ini = sub.add_parser(NAME, help="copy the shipped example scenarios into a new folder")
    ini.add_argument("dir", help="a folder that does not exist yet (or is empty)")
    ini.set_defaults(func=cmd)


def cmd(args) -> int:
    from uvdp_mj.core.data import copy_examples

    dest = Path(args.dir)
    try:
        files = copy_examples(dest)
    except FileExistsError as exc:
        raise UvdpInputError(f"uvdp init: {exc} (choose a new folder)") from None
    folders = sorted({f.parent.relative_to(dest).as_posix() for f in files} - {"."})
    print(f"copied {len(files)} example files into {dest}/ (folders: {', '.join(folders)})")
    print(f'next: uvdp run {dest / "paper_case.toml"}   (models are named, e.g. model = "rov6dof")')
    return common.EXIT_OK

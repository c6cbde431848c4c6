"""Where numba caches the compiled kernels: one folder per version of the sources.

numba invalidates a cached function only when *its own* file changes, not when a function it
inlines from another file does (the closed loop inlines the plant and every controller kernel).
Keying the cache folder on a hash of all the project's sources makes a stale kernel impossible.
Override the location with UVDP_CACHE_DIR.
"""

import hashlib
import os
from pathlib import Path

_PKG = Path(__file__).resolve().parents[1]  # uvdp_mj/ (this file is uvdp_mj/core/)


def configure() -> Path:
    h = hashlib.sha1()
    # uvdp_mj/ and the controllers (uvdp_mj/controllers in a wheel, ../controllers in a checkout)
    ctrl = _PKG / "controllers"
    folders = (_PKG, ctrl if ctrl.is_dir() else _PKG.parent / "controllers")
    for folder in folders:
        for f in sorted(folder.rglob("*.py")):  # sub-packages too (uvdp_mj.navigation)
            h.update(f.name.encode())
            h.update(f.read_bytes())
    base = Path(os.environ.get("UVDP_CACHE_DIR", Path.home() / ".cache" / "uvdp_mj"))
    folder = base / f"numba-{h.hexdigest()[:16]}"
    import sys

    if "numba" in sys.modules:  # imported before uvdp_mj: set its configuration directly
        sys.modules["numba"].config.CACHE_DIR = str(folder)
    else:  # read by numba when it is first imported; a process that draws only never loads it
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
    return folder


CACHE_DIR = configure()

"""Where numba caches the compiled kernels: one folder per version of the sources.

numba invalidates a cached function only when *its own* file changes, not when a function it
inlines from another file does (the closed loop inlines the plant and every controller kernel).
Keying the cache folder on a hash of all the project's sources makes a stale kernel impossible.
Override the location with UVDP_CACHE_DIR.
"""

import hashlib
import os
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[1]


def configure() -> Path:
    h = hashlib.sha1()
    for pkg in ("uvdp_mj", "controllers"):
        for f in sorted((_ROOT / pkg).glob("*.py")):
            h.update(f.name.encode())
            h.update(f.read_bytes())
    base = Path(os.environ.get("UVDP_CACHE_DIR", Path.home() / ".cache" / "uvdp_mj"))
    folder = base / f"numba-{h.hexdigest()[:16]}"
    import numba

    numba.config.CACHE_DIR = str(folder)
    return folder


CACHE_DIR = configure()

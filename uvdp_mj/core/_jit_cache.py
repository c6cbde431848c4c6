"""Where numba caches the compiled kernels: one folder per version of the sources.

numba invalidates a cached function only when *its own* file changes, not when a function it
inlines from another file does (the closed loop inlines the plant and every controller kernel).
Keying the cache folder on a hash of the sources a kernel can reach makes a stale kernel
impossible: every module of the layers a kernel may inline from (core … simulation, and the
controllers) and, in the layers above (studies, envs, interfaces: nothing below imports them),
the modules that compile kernels of their own. An edit to the command line or a figure therefore
does not recompile the loop. Override the location with UVDP_CACHE_DIR.
"""

import hashlib
import os
import re
from pathlib import Path

_PKG = Path(__file__).resolve().parents[1]  # uvdp_mj/ (this file is uvdp_mj/core/)


# the layers above simulation (uvdp_mj._layers ranks 7-8): no kernel below them imports them
_ABOVE_KERNELS = ("studies", "envs", "interfaces")
_IMPORTS_NUMBA = re.compile(rb"^\s*(from numba\b|import numba\b)", re.M)


def source_hash(pkg: Path = _PKG) -> str:
    """The hash that names the cache folder: the sources a compiled kernel can reach (above)."""
    h = hashlib.sha1()
    # uvdp_mj/ and the controllers (uvdp_mj/controllers in a wheel, ../controllers in a checkout)
    ctrl = pkg / "controllers"
    folders = (pkg, ctrl if ctrl.is_dir() else pkg.parent / "controllers")
    for folder in folders:
        for f in sorted(folder.rglob("*.py")):  # sub-packages too (uvdp_mj.navigation)
            src = f.read_bytes()
            # above the simulation layer (its sub-packages too: interfaces/commands/) only a
            # module that compiles kernels itself counts
            layer = f.relative_to(folder).parts[0]
            if layer in _ABOVE_KERNELS and not _IMPORTS_NUMBA.search(src):
                continue
            h.update(f.name.encode())
            h.update(src)
    return h.hexdigest()[:16]


def configure() -> Path:
    base = Path(os.environ.get("UVDP_CACHE_DIR", Path.home() / ".cache" / "uvdp_mj"))
    folder = base / f"numba-{source_hash()}"
    import sys

    if "numba" in sys.modules:  # imported before uvdp_mj: set its configuration directly
        sys.modules["numba"].config.CACHE_DIR = str(folder)
    else:  # read by numba when it is first imported; a process that draws only never loads it
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
    return folder


CACHE_DIR = configure()

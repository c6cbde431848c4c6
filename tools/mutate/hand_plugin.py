"""pytest plugin for the hand mutations (``-p hand_plugin``): ``uvdp_mj.controllers`` from the copy.

The editable install maps ``uvdp_mj.controllers`` to the work tree's ``controllers/``; in the scratch
copy the package must come from the copy's folder (a mutant there, and ``study.code_version``'s
roots), so it is imported from ``$UVDP_HAND_ROOT/controllers`` before anything else; then the
``nojit_plugin`` (every simulation on the Python engine).
"""

import importlib.util
import os
import sys
from pathlib import Path

_root = os.environ.get("UVDP_HAND_ROOT")
if _root:
    _init = Path(_root) / "controllers" / "__init__.py"
    _spec = importlib.util.spec_from_file_location(
        "uvdp_mj.controllers", _init, submodule_search_locations=[str(_init.parent)]
    )
    _mod = importlib.util.module_from_spec(_spec)
    sys.modules["uvdp_mj.controllers"] = _mod
    _spec.loader.exec_module(_mod)
    import uvdp_mj

    uvdp_mj.controllers = _mod

import nojit_plugin  # noqa: E402,F401

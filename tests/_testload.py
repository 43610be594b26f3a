"""Load a helper module of the tests by its path, once.

The tests are not a package, so a helper that lives in another test folder (``calib/synth_pairs.py``,
``radar/pointtarget.py``, ...) cannot be imported by name; this loads it from its file and registers it in
``sys.modules`` under a name of its own, so that every test module shares one copy.  (pytest puts ``tests/`` on
``sys.path`` when it reads ``tests/conftest.py``, which is how test modules import this one.)
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

#: The tests folder.
TESTS = Path(__file__).resolve().parent


def load_helper(name: str, relative_path: str) -> ModuleType:
    """The module in ``tests/<relative_path>``, registered as ``sys.modules[name]`` (loaded on first use)."""
    module = sys.modules.get(name)
    if module is None:
        path = TESTS / relative_path
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            raise ImportError(f"cannot load test helper {path}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return module

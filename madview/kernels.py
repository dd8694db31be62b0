"""Choosing between a compiled kernel and its numpy reference path (LZSS, the scene step).

Each compiled kernel is an optional Cython extension; the numpy path is always there. The choice
is made on first use (importing a module that has a kernel imports no extension) and can be
refused by an environment variable set to :data:`FORCE_NUMPY`.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable

#: the value of a kernel's environment variable (MADVIEW_LZSS, MADVIEW_SCENE) that forces numpy
FORCE_NUMPY = "numpy"


def choose(env: str, extension: str, compiled: Callable, numpy_path: Callable) -> tuple[Callable, str]:
    """(the function to use, ``"cython"`` or ``"numpy"``): ``compiled`` when the module
    ``extension`` imports and ``$env`` is not :data:`FORCE_NUMPY`, else ``numpy_path``."""
    if os.environ.get(env, "").strip().lower() == FORCE_NUMPY:
        return numpy_path, "numpy"
    try:
        importlib.import_module(extension)
    except ImportError:
        return numpy_path, "numpy"
    return compiled, "cython"

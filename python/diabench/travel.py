"""How Python predictor objects given to :func:`diabench.run` or :func:`diabench.bench`
reach the harness's worker processes when no plain ``py:`` entry serves:

- an *instance* is pickled into the run's folder and unpickled by :class:`Unpickled`,
  which the workers load as ``py:diabench.travel:Unpickled`` with the pickle's path as
  its keyword argument; its class is imported by module name in the worker, so it must
  be importable there (not ``__main__``, not a local class);
- a class of a *source-tree package* is made by :class:`Imported`, whose keyword
  arguments carry the package's digest (the cache key then follows its files).
"""

from __future__ import annotations

import importlib
import pickle
from typing import Any


class Unpickled:
    """The predictor pickled at ``path``: its ``predict`` is the original's.
    ``class_source`` (the digest of the class's file) is not used here: it is in the
    keyword arguments so that the harness's cache key changes when that file does."""

    def __init__(self, path: str, class_source: str = "") -> None:
        with open(path, "rb") as f:
            self.inner = pickle.load(f)
        self.predict = self.inner.predict


class Imported:
    """A class of a package imported from a source tree (not installed): made as
    ``module.name(**kwargs)``. ``source`` (the digest of the package's files) is not used
    here: it is in the keyword arguments so that the harness's cache key, which hashes
    the keyword-argument file but only names modules, changes when the package does."""

    def __init__(
        self, module: str, name: str, kwargs: dict[str, Any] | None = None, source: str = ""
    ) -> None:
        cls = getattr(importlib.import_module(module), name)
        self.inner = cls(**(kwargs or {}))
        self.predict = self.inner.predict

"""How a predictor *instance* given to :func:`diabench.run` or :func:`diabench.bench`
reaches the harness's worker processes: pickled into the run's folder, then unpickled by
:class:`Unpickled`, which the workers load as ``py:diabench.travel:Unpickled`` with the
pickle's path as its one keyword argument. The instance's class is imported by its module
in the worker, so it must be importable there (not ``__main__``, not a local class)."""

from __future__ import annotations

import pickle


class Unpickled:
    """The predictor pickled at ``path``: its ``predict`` is the original's.
    ``class_source`` (the digest of the class's file) is not used here: it is in the
    keyword arguments so that the harness's cache key changes when that file does."""

    def __init__(self, path: str, class_source: str = "") -> None:
        with open(path, "rb") as f:
            self.inner = pickle.load(f)
        self.predict = self.inner.predict

"""The numpy reference baselines as plug-in files: ``py:examples/python/baselines.py:ConstantVelocity``
and ``py:examples/python/baselines.py:NearestGap`` (the same classes as
``diabench.baselines``, which the venv has installed)."""

from diabench.baselines import ConstantVelocity, NearestGap

__all__ = ["ConstantVelocity", "NearestGap"]

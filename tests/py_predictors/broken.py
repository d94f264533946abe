"""Predictors that break the protocol, one way each (tests/py_predictor.rs)."""

import numpy as np

from diabench import Batch, Output


def _uniform(batch: Batch) -> np.ndarray:
    sizes = batch.sizes()
    return np.repeat(1.0 / sizes, sizes)


def _explode(depth: int) -> None:
    if depth == 0:
        raise ValueError("the model exploded on purpose")
    _explode(depth - 1)


class Raises:
    def predict(self, batch: Batch) -> Output:
        _explode(2)
        return Output(probs=_uniform(batch))


class WrongShape:
    def predict(self, batch: Batch) -> Output:
        return Output(probs=np.append(_uniform(batch), 0.0))


class NanProbs:
    def predict(self, batch: Batch) -> Output:
        probs = _uniform(batch)
        probs[-1] = np.nan
        return Output(probs=probs)


class IntProbs:
    def predict(self, batch: Batch) -> Output:
        return Output(probs=np.zeros(batch.nodes, dtype=np.int64))


class RaisesInInit:
    def __init__(self) -> None:
        raise RuntimeError("cannot find my weights")

    def predict(self, batch: Batch) -> Output:
        return Output(probs=_uniform(batch))


class Sleeps:
    """Answers, but takes 0.3 s a batch: past a --predict-timeout of 0.1 s."""

    def predict(self, batch: Batch) -> Output:
        import time

        time.sleep(0.3)
        return Output(probs=_uniform(batch))

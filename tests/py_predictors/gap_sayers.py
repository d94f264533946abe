"""Predictors that always say the same thing about who passes whom (tests/closed_loop.rs).

Each frame's graph holds the ego's own DIA and the gaps of the other streams at its
active point (ids ``p<path>|<front>|<rear>``). ``PassesAhead`` puts all its probability
on a gap whose rear bound is another vehicle (the ego inserts in front of it: passes the
point ahead of it); ``PassesBehind`` on a gap whose front bound is another vehicle (the
ego goes after it). A graph without such a gap gets the uniform answer.
"""

import numpy as np

from diabench import Batch, Output


def _say(batch: Batch, bound: int) -> Output:
    probs = np.zeros(batch.nodes)
    for g in range(batch.graphs):
        lo, hi = int(batch.offsets[g]), int(batch.offsets[g + 1])
        ego = batch.ego_ids[g] if batch.ego_ids else None
        picked = [
            j
            for j in range(lo, hi)
            if batch.dia_ids
            and batch.dia_ids[j].split("|")[bound] not in ("free", "range", ego)
            and not batch.dia_ids[j].split("|")[bound].startswith(("stop:", "red:"))
        ]
        chosen = picked or list(range(lo, hi))
        probs[chosen] = 1.0 / len(chosen)
    return Output(probs=probs)


class PassesAhead:
    def predict(self, batch: Batch) -> Output:
        return _say(batch, 2)


class PassesBehind:
    def predict(self, batch: Batch) -> Output:
        return _say(batch, 1)

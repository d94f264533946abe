"""Labelled samples for training outside diabench: what ``diabench export`` writes.

``diabench export --data FILE.diab… --out FILE.npz`` writes one numpy ``.npz``: the
graphs of every sample file, ragged ("CSR") — graph ``g`` owns the node rows
``graph_offsets[g]:graph_offsets[g + 1]`` of ``features`` and ``mask``, the same layout
as a predictor's :class:`~diabench.Batch`. ``numpy.load`` reads it as it is (no pickles);
:func:`load_npz` reads it into :class:`Samples`, checking its shapes, and
:func:`TorchDataset` (only with PyTorch installed; torch is imported when first asked
for, so this module works without it) serves it to a ``torch.utils.data.DataLoader``
with :func:`collate` (ragged batches) or :func:`collate_padded` (padded batches).

The arrays (format version 1; ``N`` nodes over all graphs, ``G`` graphs, ``H`` history
steps, ``F`` features, ``S`` scenes, ``D`` input files):

- ``format_version`` int64 ``()``: 1.
- ``features`` float32 ``[N, H, F]``: Table I features, oldest step first, raw units.
- ``mask`` uint8 ``[N, H]``: 1 = the DIA existed at that step (else the entry repeats
  the nearest newer one).
- ``graph_offsets`` int64 ``[G + 1]``: 0 … N; every graph has ≥ 1 node, node 0 is the
  ego's own front gap (the reference DIA).
- ``label_class`` int64 ``[G]``: the inserted DIA's index within its graph.
- ``y`` float32 ``[G, 3]``: ``y_s1`` (m), ``y_s2`` (m), ``y_t`` (s).
- ``time`` float32 ``[G]``: simulation time of the frame (s).
- ``scene`` int32 ``[G]``: index into ``scene_id``, ``scene_family``, ``scene_regulation``
  (unicode ``[S]``).
- ``run`` int32 ``[G]``: the scenario run, unique across files: split by run, never by
  frame.
- ``file`` int32 ``[G]``: index into ``file_names`` (the inputs as given to ``export``)
  and ``file_provenance`` (each file's provenance, JSON text), unicode ``[D]``.
- ``interactive`` bool ``[G]``: the graph has ≥ 2 candidate DIAs.
- ``event_kind`` uint8 ``[G]``: index into ``event_kind_names`` (unicode ``[4]``:
  crossing, merge, lane_change, stop_line).
- ``feature_names`` unicode ``[F]``: ``l``, ``theta``, ``v_f``, … (Table I order).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from typing import Any, NamedTuple, Sequence

import numpy as np
import numpy.typing as npt

#: The export layout this module reads (``format_version`` in the file).
FORMAT_VERSION = 1

_ARRAYS = (
    "features",
    "mask",
    "graph_offsets",
    "label_class",
    "y",
    "time",
    "scene",
    "run",
    "file",
    "interactive",
    "event_kind",
)
_STRINGS = (
    "feature_names",
    "event_kind_names",
    "scene_id",
    "scene_family",
    "scene_regulation",
    "file_names",
    "file_provenance",
)


class Graph(NamedTuple):
    """One labelled graph (views into :class:`Samples`' arrays, not copies)."""

    #: float32 ``[nodes, history, features]``.
    features: npt.NDArray[np.float32]
    #: uint8 ``[nodes, history]``.
    mask: npt.NDArray[np.uint8]
    #: The inserted DIA's index among this graph's nodes.
    label_class: int
    #: float32 ``[3]``: ``y_s1``, ``y_s2``, ``y_t``.
    y: npt.NDArray[np.float32]


@dataclass(frozen=True)
class Samples:
    """An export's arrays (see the module docstring for each one's meaning)."""

    features: npt.NDArray[np.float32]
    mask: npt.NDArray[np.uint8]
    graph_offsets: npt.NDArray[np.int64]
    label_class: npt.NDArray[np.int64]
    y: npt.NDArray[np.float32]
    time: npt.NDArray[np.float32]
    scene: npt.NDArray[np.int32]
    run: npt.NDArray[np.int32]
    file: npt.NDArray[np.int32]
    interactive: npt.NDArray[np.bool_]
    event_kind: npt.NDArray[np.uint8]
    feature_names: tuple[str, ...]
    event_kind_names: tuple[str, ...]
    scene_id: tuple[str, ...]
    scene_family: tuple[str, ...]
    scene_regulation: tuple[str, ...]
    file_names: tuple[str, ...]
    file_provenance: tuple[str, ...]

    def __len__(self) -> int:
        return self.graphs

    @property
    def graphs(self) -> int:
        """Number of graphs (labelled frames)."""
        return len(self.graph_offsets) - 1

    @property
    def nodes(self) -> int:
        """Number of node rows over all graphs."""
        return int(self.graph_offsets[-1])

    @property
    def history(self) -> int:
        return int(self.features.shape[1])

    def sizes(self) -> npt.NDArray[np.int64]:
        """Nodes per graph, ``[graphs]``."""
        return np.diff(self.graph_offsets)

    def label_node(self) -> npt.NDArray[np.int64]:
        """Each graph's inserted DIA as a row of ``features``, ``[graphs]``."""
        return self.graph_offsets[:-1] + self.label_class

    def graph(self, i: int) -> Graph:
        """Graph ``i``: ``(features [nodes, history, F], mask [nodes, history],
        label_class, y [3])``."""
        if not -self.graphs <= i < self.graphs:
            raise IndexError(f"graph {i} of {self.graphs}")
        i %= self.graphs
        lo, hi = int(self.graph_offsets[i]), int(self.graph_offsets[i + 1])
        return Graph(
            self.features[lo:hi], self.mask[lo:hi], int(self.label_class[i]), self.y[i]
        )

    def select(self, graphs: npt.ArrayLike) -> Samples:
        """The graphs at ``graphs`` (indices or a boolean mask over graphs), in that
        order, as a new :class:`Samples` (e.g. ``s.select(np.isin(s.run, val_runs))``)."""
        idx = np.arange(self.graphs)[np.asarray(graphs)]
        sizes = self.sizes()[idx]
        offsets = np.zeros(len(idx) + 1, dtype=np.int64)
        np.cumsum(sizes, out=offsets[1:])
        rows = np.repeat(self.graph_offsets[idx] - offsets[:-1], sizes) + np.arange(
            offsets[-1]
        )
        per_graph = {
            f.name: getattr(self, f.name)[idx]
            for f in fields(self)
            if f.name in _ARRAYS and f.name not in ("features", "mask", "graph_offsets")
        }
        names = {f.name: getattr(self, f.name) for f in fields(self) if f.name in _STRINGS}
        return Samples(
            features=self.features[rows],
            mask=self.mask[rows],
            graph_offsets=offsets,
            **per_graph,
            **names,
        )


def load_npz(path: str | os.PathLike[str]) -> Samples:
    """Reads a ``diabench export`` file, checking its version and shapes.

    Raises ``ValueError`` naming the file and what is wrong.
    """
    with np.load(path, allow_pickle=False) as z:
        missing = [k for k in ("format_version", *_ARRAYS, *_STRINGS) if k not in z.files]
        if missing:
            raise ValueError(f"{path}: not a diabench export (missing {', '.join(missing)})")
        version = int(z["format_version"])
        if version != FORMAT_VERSION:
            raise ValueError(
                f"{path}: export format version {version}, but this diabench reads {FORMAT_VERSION}"
            )
        fields: dict[str, Any] = {k: z[k] for k in _ARRAYS}
        fields.update({k: tuple(str(s) for s in z[k]) for k in _STRINGS})
    s = Samples(**fields)
    _check(s, str(path))
    return s


def _check(s: Samples, path: str) -> None:
    def fail(what: str) -> None:
        raise ValueError(f"{path}: {what}")

    g = s.graphs
    if s.features.ndim != 3 or s.features.shape[2] != len(s.feature_names):
        fail(f"features {s.features.shape} do not match {len(s.feature_names)} feature names")
    if s.mask.shape != s.features.shape[:2]:
        fail(f"mask {s.mask.shape}, features {s.features.shape}")
    o = s.graph_offsets
    if o.ndim != 1 or o.size == 0 or o[0] != 0 or o[-1] != len(s.features) or np.any(np.diff(o) < 1):
        fail("graph_offsets must rise from 0 to the node count, every graph ≥ 1 node")
    for k in ("label_class", "time", "scene", "run", "file", "interactive", "event_kind"):
        if getattr(s, k).shape != (g,):
            fail(f"{k} {getattr(s, k).shape}, expected ({g},)")
    if s.y.shape != (g, 3):
        fail(f"y {s.y.shape}, expected ({g}, 3)")
    if np.any(s.label_class < 0) or np.any(s.label_class >= s.sizes()):
        fail("a label_class is outside its graph")
    if np.any((s.scene < 0) | (s.scene >= len(s.scene_id))):
        fail("a scene index is outside scene_id")
    if np.any((s.file < 0) | (s.file >= len(s.file_names))):
        fail("a file index is outside file_names")


def _torch() -> Any:
    try:
        import torch
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "diabench.data.TorchDataset needs PyTorch (pip install torch); "
            "load_npz works without it"
        ) from e
    return torch


_TORCH_DATASET: Any = None


def _make_torch_dataset() -> Any:
    """Defines :class:`TorchDataset` on first use (torch imported then, not before)."""
    global _TORCH_DATASET
    if _TORCH_DATASET is not None:
        return _TORCH_DATASET
    torch = _torch()

    class TorchDataset(torch.utils.data.Dataset):  # type: ignore[name-defined]
        """A :class:`Samples` (or the path of an export) as a map-style
        ``torch.utils.data.Dataset``. Item ``i`` is a dict of tensors sharing memory
        with the arrays: ``features`` float32 ``[nodes, history, F]``, ``mask`` bool
        ``[nodes, history]``, ``label_class`` int64 ``()``, ``y`` float32 ``[3]``,
        ``run`` int64 ``()``. Batch them with :func:`collate` (ragged, the default to
        pass as ``collate_fn``) or :func:`collate_padded`."""

        def __init__(self, samples: Samples | str | os.PathLike[str]) -> None:
            self.samples = samples if isinstance(samples, Samples) else load_npz(samples)

        def __len__(self) -> int:
            return self.samples.graphs

        def __getitem__(self, i: int) -> dict[str, Any]:
            g = self.samples.graph(i)
            return {
                "features": torch.from_numpy(g.features),
                "mask": torch.from_numpy(g.mask).bool(),
                "label_class": torch.tensor(g.label_class, dtype=torch.int64),
                "y": torch.from_numpy(g.y),
                "run": torch.tensor(int(self.samples.run[i]), dtype=torch.int64),
            }

    _TORCH_DATASET = TorchDataset
    return TorchDataset


def collate(items: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Ragged batch of :class:`TorchDataset` items (for ``DataLoader(collate_fn=…)``):
    the graphs' nodes concatenated, as in a predictor's :class:`~diabench.Batch`.

    Returns ``features`` float32 ``[nodes, history, F]``, ``mask`` bool
    ``[nodes, history]``, ``offsets`` int64 ``[B + 1]`` (graph ``b`` owns rows
    ``offsets[b]:offsets[b + 1]``), ``graph_index`` int64 ``[nodes]`` (each row's graph,
    for scatter/segment ops), ``label_class`` int64 ``[B]`` (within each graph),
    ``label_node`` int64 ``[B]`` (the same as a row index), ``y`` float32 ``[B, 3]`` and
    ``run`` int64 ``[B]``.
    """
    torch = _torch()
    sizes = torch.tensor([len(it["features"]) for it in items], dtype=torch.int64)
    offsets = torch.zeros(len(items) + 1, dtype=torch.int64)
    offsets[1:] = torch.cumsum(sizes, 0)
    label_class = torch.stack([it["label_class"] for it in items])
    return {
        "features": torch.cat([it["features"] for it in items]),
        "mask": torch.cat([it["mask"] for it in items]),
        "offsets": offsets,
        "graph_index": torch.repeat_interleave(torch.arange(len(items)), sizes),
        "label_class": label_class,
        "label_node": offsets[:-1] + label_class,
        "y": torch.stack([it["y"] for it in items]),
        "run": torch.stack([it["run"] for it in items]),
    }


def collate_padded(items: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Padded batch of :class:`TorchDataset` items: every graph padded with zero nodes
    to the batch's largest, ``M`` nodes.

    Returns ``features`` float32 ``[B, M, history, F]`` (zeros past a graph's nodes),
    ``mask`` bool ``[B, M, history]`` (False there), ``node_mask`` bool ``[B, M]``
    (True for real nodes: mask logits with it before a softmax), ``sizes`` int64
    ``[B]``, ``label_class`` int64 ``[B]``, ``y`` float32 ``[B, 3]``, ``run`` int64
    ``[B]``.
    """
    torch = _torch()
    b = len(items)
    sizes = torch.tensor([len(it["features"]) for it in items], dtype=torch.int64)
    m = int(sizes.max()) if b else 0
    h, f = items[0]["features"].shape[1:] if b else (0, 0)
    features = torch.zeros((b, m, h, f), dtype=torch.float32)
    mask = torch.zeros((b, m, h), dtype=torch.bool)
    node_mask = torch.zeros((b, m), dtype=torch.bool)
    for i, it in enumerate(items):
        n = len(it["features"])
        features[i, :n] = it["features"]
        mask[i, :n] = it["mask"]
        node_mask[i, :n] = True
    return {
        "features": features,
        "mask": mask,
        "node_mask": node_mask,
        "sizes": sizes,
        "label_class": torch.stack([it["label_class"] for it in items]),
        "y": torch.stack([it["y"] for it in items]),
        "run": torch.stack([it["run"] for it in items]),
    }


def __getattr__(name: str) -> Any:
    # PEP 562: `TorchDataset` exists only once asked for, so importing this module
    # never imports torch.
    if name == "TorchDataset":
        return _make_torch_dataset()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

"""The SGN in PyTorch, the same function as the harness's ``sgn`` predictor.

``diabench export-model --model models/sgn-roundabout --out FILE.safetensors`` writes a
trained SGN's weights under the names of this module's ``state_dict`` (PyTorch layout:
``nn.Linear`` weights ``[out, in]``, ``nn.GRU`` gates stacked (r, z, n)); :func:`load`
reads the file into :class:`Sgn` and its :class:`Normalizer`, and :class:`TorchSgn` runs
it in the loop as a Python predictor::

    diabench bench --suite scenarios/suites/ci.toml --out OUT --jobs 2 \\
        --predictors sgn,torch=py:examples/torch-sgn/sgn_torch.py:TorchSgn

The equations are those of ``harness/sgn/src/model.rs`` (``Sgn::forward``) and of the
f32 path the harness runs (``harness/sgn/src/fast.rs``), paper §V eqs. 1–15; the heads
(``harness/sgn/src/heads.rs``) are decoded in float64 as there:

- inputs standardised per feature, ``(x - mean) / std`` in float32;
- eq. 1: ``x_{j→i} = relative([x_i; x_j])`` for every node j and step (node 0 = i);
- eqs. 2–3: a GRU over each relative node's history and one over the reference
  node's own, from h = 0; the last hidden states ĥ_{j→i}, ĥ_i;
- eq. 4: ``h_{j→i} = tanh(enc1(ĥ_{j→i}))``;
- eqs. 5–6: ``a_jk = att_out(tanh(att_left(h_j) + att_right(h_k)))``, softmax over the
  graph's nodes k (uniform 1/n for the ``uniform-attention`` ablation);
- eq. 7: ``h̄_j = Σ_k α_jk h_k``;
- eqs. 8–9: ``h_ij = tanh(enc2([ĥ_{j→i}; ĥ_i]))`` (``no-concat``: ĥ_i alone);
- eq. 10: ``o_ij = tanh(pred((1 + ε)·h̄_j + h_ij))``;
- eq. 15: insertion score ``s = insertion(o)``, ``w = 1/(1 + exp(s))``, normalised per
  graph (``Σw + 1e-12``);
- eqs. 11–14: ``mixture(o)`` → per component a logit (softmax over the M components),
  a standardised mean and a Cholesky factor ``A`` (diagonal ``exp(clamp(c, -7, 7))``,
  below it ``l21, l31, l32``); in original units the mean is ``μ·σ + m`` and the
  covariance ``D (A Aᵀ + k I) D``, ``D = diag(σ)``, ``k`` the covariance floor. The
  predictor answers its lower-Cholesky factor ``D·chol(A Aᵀ + k I)``.

Dropout is off (eval mode), as in the harness. Needs ``torch`` and ``numpy``;
``safetensors`` is used when installed, else the file is read with numpy.
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Union

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

from diabench import FEATURE_NAMES, Batch, Output

#: What ``diabench export-model`` writes into ``__metadata__``.
FORMAT = "diabench-sgn"
FORMAT_VERSION = "1"

#: Where ``make torch-example`` exports the shipped model (models/sgn-roundabout).
DEFAULT_WEIGHTS = (
    Path(__file__).resolve().parents[2] / "target" / "torch-sgn" / "sgn-roundabout.safetensors"
)

#: Environment variable naming the weights when the constructor is given none.
WEIGHTS_ENV = "DIABENCH_TORCH_SGN_WEIGHTS"

PathLike = Union[str, os.PathLike]


# --- the file ---------------------------------------------------------------------------


def read_safetensors(path: PathLike) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    """(tensors by name, ``__metadata__``) of a safetensors file of F32 tensors."""
    try:
        from safetensors import safe_open
    except ImportError:
        return _read_safetensors_numpy(path)
    with safe_open(os.fspath(path), framework="pt") as f:
        return {k: f.get_tensor(k) for k in f.keys()}, dict(f.metadata() or {})


def _read_safetensors_numpy(path: PathLike) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    """The safetensors format by hand: u64 little-endian header length, JSON header,
    then the raw data each tensor's ``data_offsets`` (relative to the data) point into."""
    data = Path(path).read_bytes()
    if len(data) < 8:
        raise ValueError(f"{path}: {len(data)} bytes, too short for a safetensors file")
    (n,) = struct.unpack("<Q", data[:8])
    if 8 + n > len(data):
        raise ValueError(f"{path}: header of {n} bytes past the end of the file")
    header = json.loads(data[8 : 8 + n])
    metadata = header.pop("__metadata__", {}) or {}
    body = memoryview(data)[8 + n :]
    tensors = {}
    for name, info in header.items():
        if info["dtype"] != "F32":
            raise ValueError(f"{path}: tensor {name} is {info['dtype']}, expected F32")
        begin, end = info["data_offsets"]
        shape = tuple(info["shape"])
        if end - begin != 4 * int(np.prod(shape)) or end > len(body):
            raise ValueError(f"{path}: tensor {name} has offsets {begin}..{end} for {shape}")
        array = np.frombuffer(body[begin:end], dtype="<f4").reshape(shape)
        tensors[name] = torch.from_numpy(array.astype(np.float32))
    return tensors, metadata


# --- the model --------------------------------------------------------------------------


@dataclass(frozen=True)
class SgnConfig:
    """The model's sizes (config.json's ``model``) and the history it was trained on."""

    variant: str
    features: int
    relative: int
    hidden: int
    encoding: int
    attention: int
    mixtures: int
    dropout: float
    covariance_floor: float
    history: int

    @property
    def concat(self) -> bool:
        return self.variant != "no-concat"

    @property
    def uniform_attention(self) -> bool:
        return self.variant == "uniform-attention"


@dataclass(frozen=True)
class Normalizer:
    """Per-feature and per-target mean and standard deviation (float32, as trained)."""

    feature_mean: npt.NDArray[np.float32]
    feature_std: npt.NDArray[np.float32]
    target_mean: npt.NDArray[np.float32]
    target_std: npt.NDArray[np.float32]

    @staticmethod
    def from_json(text: str) -> "Normalizer":
        n = json.loads(text)
        keys = ("feature_mean", "feature_std", "target_mean", "target_std")
        return Normalizer(*(np.asarray(n[k], dtype=np.float32) for k in keys))


class Sgn(nn.Module):
    """The SGN's modules, named as the exported tensors (``load_state_dict`` 1:1)."""

    def __init__(self, cfg: SgnConfig) -> None:
        super().__init__()
        f, r, g, e = cfg.features, cfg.relative, cfg.hidden, cfg.encoding
        a, m = cfg.attention, cfg.mixtures
        self.mixtures = m
        self.concat = cfg.concat
        self.uniform_attention = cfg.uniform_attention
        self.relative = nn.Linear(2 * f, r)
        self.gru_relative = nn.GRU(r, g, batch_first=True)
        self.gru_reference = nn.GRU(f, g, batch_first=True)
        self.enc1 = nn.Linear(g, e)
        self.att_left = nn.Linear(e, a)
        self.att_right = nn.Linear(e, a, bias=False)
        self.att_out = nn.Linear(a, 1, bias=False)
        self.enc2 = nn.Linear(2 * g if cfg.concat else g, e)
        self.pred = nn.Linear(e, e)
        self.mixture = nn.Linear(e, 10 * m)
        self.insertion = nn.Linear(e, 1)
        self.epsilon = nn.Parameter(torch.zeros(1))
        self.dropout = nn.Dropout(cfg.dropout)

    def forward(
        self, x: torch.Tensor, node_mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Shapes: ``x`` [B, N, H, F] standardised features, node 0 of each graph the
        reference DIA, padding rows anything; ``node_mask`` [B, N] bool, True for real
        nodes. Returns insertion scores s [B, N], raw mixture outputs [B, N, M, 10]
        (logit, mean ×3, Cholesky ×6; standardised) and attention α [B, N, N]."""
        b, n, h, f = x.shape
        # Eq. 1: relative node features from [x_i; x_j].
        x_ref = x[:, :1]  # [B, 1, H, F]
        pair = torch.cat([x_ref.expand(b, n, h, f), x], dim=3)  # [B, N, H, 2F]
        rel = self.relative(pair)  # [B, N, H, R]
        # Eqs. 2–3: the GRUs' last hidden states (h = 0 before the first step).
        _, h_rel = self.gru_relative(rel.reshape(b * n, h, rel.shape[-1]))  # [1, B·N, G]
        h_rel = h_rel[0].reshape(b, n, -1)  # [B, N, G]
        _, h_ref = self.gru_reference(x_ref.reshape(b, h, f))  # [1, B, G]
        h_ref = h_ref[0].reshape(b, 1, -1)  # [B, 1, G]
        # Eq. 4.
        enc = self.dropout(torch.tanh(self.enc1(h_rel)))  # [B, N, E]
        # Eqs. 5–6: softmax over the graph's real nodes k.
        valid = node_mask[:, None, :].expand(b, n, n)  # [B, N, N]
        if self.uniform_attention:
            scores = torch.zeros(b, n, n, dtype=x.dtype, device=x.device)
        else:
            left = self.att_left(enc)[:, :, None, :]  # [B, N, 1, A]
            right = self.att_right(enc)[:, None, :, :]  # [B, 1, N, A]
            scores = self.att_out(torch.tanh(left + right)).squeeze(-1)  # [B, N, N]
        alpha = torch.softmax(scores.masked_fill(~valid, -1.0e9), dim=2) * valid
        # Eq. 7.
        aggregated = alpha @ enc  # [B, N, E]
        # Eqs. 8–9.
        h_ref_n = h_ref.expand(b, n, h_ref.shape[-1])
        edge_in = torch.cat([h_rel, h_ref_n], dim=2) if self.concat else h_ref_n
        edge = torch.tanh(self.enc2(edge_in))  # [B, N, E]
        # Eq. 10.
        o = self.dropout(torch.tanh(self.pred(aggregated * (1.0 + self.epsilon) + edge)))
        # Eqs. 11–15: the heads.
        mixture = self.mixture(o).reshape(b, n, self.mixtures, 10)
        score = self.insertion(o).squeeze(-1)  # [B, N]
        return score, mixture, alpha


def load(path: PathLike) -> tuple[Sgn, Normalizer, SgnConfig]:
    """The model of a ``diabench export-model`` file (in eval mode), its normalizer and
    config. Fails naming the file on another format or a tensor that does not fit."""
    tensors, meta = read_safetensors(path)
    if meta.get("format") != FORMAT or meta.get("layout") != "pytorch":
        raise ValueError(
            f"{path}: not a `diabench export-model` file (format {meta.get('format')!r}, "
            f"layout {meta.get('layout')!r}; expected {FORMAT!r}, 'pytorch')"
        )
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{path}: format version {meta.get('format_version')}, this loader reads "
            f"{FORMAT_VERSION}"
        )
    c = json.loads(meta["config"])
    sizes = ("features", "relative", "hidden", "encoding", "attention", "mixtures")
    cfg = SgnConfig(
        variant=c["variant"],
        **{k: int(c[k]) for k in sizes},
        dropout=float(c["dropout"]),
        covariance_floor=float(c["covariance_floor"]),
        history=int(meta["history"]),
    )
    names = tuple(json.loads(meta["feature_names"]))
    if names != FEATURE_NAMES:
        raise ValueError(f"{path}: trained on features {names}, diabench has {FEATURE_NAMES}")
    model = Sgn(cfg)
    model.load_state_dict(tensors, strict=True)
    model.eval()
    return model, Normalizer.from_json(meta["normalizer"]), cfg


# --- the heads (float64, as harness/sgn/src/heads.rs) -----------------------------------


def insertion_probabilities(
    score: npt.NDArray[np.float32], offsets: npt.NDArray[np.int64]
) -> npt.NDArray[np.float64]:
    """Eq. 15: ``w = 1/(1 + exp(s))`` per node, over its graph's ``Σw + 1e-12``."""
    with np.errstate(over="ignore"):
        w = 1.0 / (1.0 + np.exp(score.astype(np.float64)))
    total = np.add.reduceat(w, offsets[:-1]) + 1e-12
    return w / np.repeat(total, np.diff(offsets))


def mixtures(
    raw: npt.NDArray[np.float32], floor: float, norm: Normalizer
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eqs. 11–14 in original units from raw outputs ``[nodes, M, 10]``: weights
    ``[nodes, M]``, means ``[nodes, M, 3]``, lower-Cholesky factors ``[nodes, M, 3, 3]``
    of ``D (A Aᵀ + k I) D``."""
    r = raw.astype(np.float64)
    logits = r[..., 0]
    e = np.exp(logits - logits.max(axis=-1, keepdims=True))
    weights = e / e.sum(axis=-1, keepdims=True)
    std = norm.target_std.astype(np.float64)
    means = r[..., 1:4] * std + norm.target_mean.astype(np.float64)
    c = r[..., 4:10]
    d = np.exp(np.clip(c[..., 0:3], -7.0, 7.0))
    a = np.zeros(r.shape[:-1] + (3, 3))
    a[..., 0, 0], a[..., 1, 1], a[..., 2, 2] = d[..., 0], d[..., 1], d[..., 2]
    a[..., 1, 0], a[..., 2, 0], a[..., 2, 1] = c[..., 3], c[..., 4], c[..., 5]
    sigma = a @ np.swapaxes(a, -1, -2) + floor * np.eye(3)
    chol = std[:, None] * np.linalg.cholesky(sigma)  # D·chol(Σ): rows scaled by σ
    return weights, means, chol


# --- the predictor ----------------------------------------------------------------------


class TorchSgn:
    """A ``diabench export-model`` file as a diabench Python predictor.

    Args:
        weights: the ``.safetensors`` file; default ``$DIABENCH_TORCH_SGN_WEIGHTS``, else
            ``target/torch-sgn/sgn-roundabout.safetensors`` (what ``make torch-example``
            exports). Give it with ``py:…/sgn_torch.py:TorchSgn:KWARGS.json``, the JSON
            ``{"weights": "FILE.safetensors"}``.
        threads: torch's intra-op threads (one step's batch is small, and ``bench`` runs
            a process per scene).
        device: where the network runs (``"cpu"``, or e.g. ``"cuda"``).
    """

    def __init__(
        self, weights: Optional[str] = None, threads: int = 1, device: str = "cpu"
    ) -> None:
        path = Path(weights or os.environ.get(WEIGHTS_ENV) or DEFAULT_WEIGHTS)
        if not path.is_file():
            raise FileNotFoundError(
                f"{path}: no such weights file (make one with `diabench export-model "
                f"--model models/sgn-roundabout --out {path}`)"
            )
        torch.set_num_threads(threads)
        self.device = torch.device(device)
        self.model, self.norm, self.cfg = load(path)
        self.model.to(self.device)
        self.mean = torch.from_numpy(self.norm.feature_mean).to(self.device)
        self.std = torch.from_numpy(self.norm.feature_std).to(self.device)

    def predict(self, batch: Batch) -> Output:
        if batch.feature_names != FEATURE_NAMES:
            raise ValueError(f"trained on {FEATURE_NAMES}, got {batch.feature_names}")
        nodes, history, f = batch.features.shape
        if history != self.cfg.history or f != self.cfg.features:
            raise ValueError(
                f"the model was trained on {self.cfg.history} steps of {self.cfg.features} "
                f"features, got [{nodes}, {history}, {f}]"
            )
        score, raw = self.run(batch)
        probs = insertion_probabilities(score, batch.offsets)
        weights, means, chol = mixtures(raw, self.cfg.covariance_floor, self.norm)
        return Output(probs=probs, weights=weights, means=means, chol=chol)

    @torch.inference_mode()
    def run(self, batch: Batch) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """The network on one ragged batch, padded to its largest graph: per real node,
        the insertion score ``[nodes]`` and raw mixture outputs ``[nodes, M, 10]``."""
        graph = torch.from_numpy(batch.graph_of_node()).to(self.device)
        within = torch.from_numpy(
            np.arange(batch.nodes, dtype=np.int64) - batch.offsets[:-1][batch.graph_of_node()]
        ).to(self.device)
        x = (torch.from_numpy(batch.features).to(self.device) - self.mean) / self.std
        n_max = int(batch.sizes().max())
        padded = x.new_zeros((batch.graphs, n_max) + tuple(x.shape[1:]))
        padded[graph, within] = x
        mask = torch.zeros(batch.graphs, n_max, dtype=torch.bool, device=self.device)
        mask[graph, within] = True
        score, mixture, _ = self.model(padded, mask)
        return (score[graph, within].cpu().numpy(), mixture[graph, within].cpu().numpy())


if __name__ == "__main__":
    import sys

    file = sys.argv[1] if len(sys.argv) > 1 else DEFAULT_WEIGHTS
    model, _, config = load(file)
    print(config)
    for key, value in model.state_dict().items():
        print(f"{key:28s} {tuple(value.shape)}")

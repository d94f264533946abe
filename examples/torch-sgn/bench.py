"""`diabench bench-model` side by side with this PyTorch SGN, on the same graphs.

    python examples/torch-sgn/bench.py [--batch 512] [--nodes 4] [--hist 2] [--threads 1]

Both sides build the same synthetic graphs (`bench-model`'s formula) of the paper's
sizes, standardise them and run the SGN over them: inference (no grad, eval mode) in
graphs/s, and training steps (forward, the loss of eq. 16, backward, Adam) in samples/s,
each at `--threads` threads. Rounds alternate — a `bench-model` process, then a PyTorch
round — and each figure is the best of its rounds, so both sides see the same shared
machine. Prints a table and the ratios; `--json` prints them as JSON instead.

Needs torch (`make torch-example` installs it into the venv); `make bench-model` runs
this. The loss is eq. 16 as `harness/sgn/src/loss.rs` computes it: the inserted edge's
3-D mixture NLL (Σ = A·Aᵀ + k·I, closed-form 3×3 Cholesky) plus the cross-entropy of
the normalised insertion weights w = 1/(1 + e^s).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sgn_torch import Sgn, SgnConfig  # noqa: E402

FEATURES = 10


def graphs(batch: int, nodes: int, hist: int) -> np.ndarray:
    """`bench-model`'s graphs: value k of graph i is ((31 i + 7 k) mod 23)/5 − 2, k over
    [nodes, hist, features] row-major. Returns [batch, nodes, hist, features]."""
    i = np.arange(batch)[:, None]
    k = np.arange(nodes * hist * FEATURES)[None, :]
    values = ((i * 31 + k * 7) % 23).astype(np.float32) / 5.0 - 2.0
    return values.reshape(batch, nodes, hist, FEATURES)


def loss(
    score: torch.Tensor,
    mixture: torch.Tensor,
    onehot: torch.Tensor,
    y: torch.Tensor,
    floor: float = 1e-3,
) -> torch.Tensor:
    """Eq. 16 (β = 1): the chosen edge's mixture NLL + insertion cross-entropy."""
    mix = (mixture * onehot[:, :, None, None]).sum(1)  # [B, M, 10]
    logits, mean, c = mix[..., 0], mix[..., 1:4], mix[..., 4:10]
    d1, d2, d3 = torch.exp(torch.clamp(c[..., 0:3], -7.0, 7.0)).unbind(-1)
    a21, a31, a32 = c[..., 3], c[..., 4], c[..., 5]
    s11 = d1**2 + floor
    s21, s31 = a21 * d1, a31 * d1
    s22 = a21**2 + d2**2 + floor
    s32 = a31 * a21 + a32 * d2
    s33 = a31**2 + a32**2 + d3**2 + floor
    l11 = torch.sqrt(s11)
    l21, l31 = s21 / l11, s31 / l11
    l22 = torch.sqrt(torch.clamp(s22 - l21**2, min=1e-12))
    l32 = (s32 - l31 * l21) / l22
    l33 = torch.sqrt(torch.clamp(s33 - l31**2 - l32**2, min=1e-12))
    e = y[:, None, :] - mean
    z1 = e[..., 0] / l11
    z2 = (e[..., 1] - l21 * z1) / l22
    z3 = (e[..., 2] - l31 * z1 - l32 * z2) / l33
    log_n = (
        -0.5 * (z1**2 + z2**2 + z3**2)
        - (torch.log(l11) + torch.log(l22) + torch.log(l33))
        - 1.5 * math.log(2 * math.pi)
    )
    log_p = torch.logsumexp(torch.log_softmax(logits, 1) + log_n, 1)
    w = torch.sigmoid(-score)
    probs = w / (w.sum(1, keepdim=True) + 1e-12)
    ce = -torch.log((probs * onehot).sum(1) + 1e-12)
    return -log_p.mean() + ce.mean()


def best_rate(items: int, iters: int, f: Callable[[], None]) -> float:
    f()
    t = time.perf_counter()
    for _ in range(iters):
        f()
    return items * iters / (time.perf_counter() - t)


class Torch:
    """The PyTorch side: one round of each measurement."""

    def __init__(self, batch: int, nodes: int, hist: int) -> None:
        cfg = SgnConfig("full", FEATURES, 32, 128, 64, 128, 3, 0.1, 1e-3, hist)
        self.model = Sgn(cfg)
        self.raw = graphs(batch, nodes, hist)
        self.mean = torch.zeros(FEATURES)
        self.std = torch.ones(FEATURES)
        self.mask = torch.ones(batch, nodes, dtype=torch.bool)
        classes = np.arange(batch) % nodes
        self.onehot = torch.from_numpy(np.eye(nodes, dtype=np.float32)[classes])
        i = np.arange(batch, dtype=np.float32)
        self.y = torch.from_numpy(np.stack([i % 7.0, np.ones_like(i), 0.5 * np.ones_like(i)], 1))
        self.optim = torch.optim.Adam(self.model.parameters(), lr=1e-3)

    def standardised(self) -> torch.Tensor:
        return (torch.from_numpy(self.raw) - self.mean) / self.std

    def infer(self) -> None:
        self.model.eval()
        with torch.inference_mode():
            self.model(self.standardised(), self.mask)

    def train_step(self) -> None:
        self.model.train()
        self.optim.zero_grad()
        score, mixture, _ = self.model(self.standardised(), self.mask)
        loss(score, mixture, self.onehot, self.y).backward()
        self.optim.step()


def diabench_round(args: argparse.Namespace) -> dict:
    cmd = [
        args.diabench, "bench-model", "--batch", str(args.batch), "--nodes", str(args.nodes),
        "--hist", str(args.hist), "--threads", str(args.threads), "--iters", str(args.iters),
        "--rounds", "1", "--skip-burn",
    ]
    return json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--diabench", default="target/release/diabench")
    p.add_argument("--batch", type=int, default=512)
    p.add_argument("--nodes", type=int, default=4)
    p.add_argument("--hist", type=int, default=2)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--iters", type=int, default=20)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    side = Torch(args.batch, args.nodes, args.hist)
    best = {"infer_rust": 0.0, "infer_torch": 0.0, "train_rust": 0.0, "train_torch": 0.0}
    for _ in range(args.rounds):
        r = diabench_round(args)
        best["infer_rust"] = max(best["infer_rust"], r["infer_graphs_per_s"])
        best["train_rust"] = max(best["train_rust"], r["train_samples_per_s"])
        best["infer_torch"] = max(best["infer_torch"], best_rate(args.batch, args.iters, side.infer))
        best["train_torch"] = max(
            best["train_torch"], best_rate(args.batch, args.iters, side.train_step)
        )
    shape = {k: getattr(args, k) for k in ("batch", "nodes", "hist", "threads", "rounds")}
    if args.json:
        print(json.dumps({**shape, **best, "torch": torch.__version__}, indent=2))
        return 0
    print(f"SGN, {shape} (best of {args.rounds} alternating rounds), torch {torch.__version__}")
    print("| | diabench | PyTorch | diabench / PyTorch |")
    print("|---|---|---|---|")
    for what, unit, key in (("inference", "graphs/s", "infer"), ("training", "samples/s", "train")):
        rust, torch_rate = best[f"{key}_rust"], best[f"{key}_torch"]
        print(f"| {what} ({unit}) | {rust:,.0f} | {torch_rate:,.0f} | {rust / torch_rate:.2f}× |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Is the autoencoder's pre-training converged? Its reconstruction error on the walking
training sequences after the configured Adam epochs, against a run ten times longer and
against full-batch L-BFGS polishing of the trained model on the noise-free objective.

    PYTHONPATH=src .venv/bin/python benchmarks/pretrain_convergence.py   # benchmarks/results/pretrain_convergence.json

The error is the MSE (rad²) of the autoencoder alone (eval mode: no masking, first layer
scaled by 1 - p) over every frame of the training sequences: the floor under which no
latent DMP can bring Table I's walking AE-DMP error. Seeds as the config (0, 1, 2), all
trained as one batch.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from aedmp.atomic import write_json_atomic  # noqa: E402
from aedmp.models.autoencoder import reconstruction_loss  # noqa: E402
from aedmp.models.training import autoencoder_from_checkpoint, train_autoencoder_runs  # noqa: E402
from aedmp.settings import AutoencoderSettings, PretrainSettings  # noqa: E402
from bench_training import walking  # noqa: E402


def error_rad2(model, data) -> float:
    x = torch.as_tensor(data.sequences, dtype=torch.float64)
    with torch.no_grad():
        z = model.eval()(x).numpy()
    return float(((data.to_radians(z) - data.radians) ** 2).mean())


def lbfgs_polish(model, data, iterations: int) -> None:
    """Full-batch L-BFGS on the eval-mode (noise-free) reconstruction loss."""
    x = torch.as_tensor(data.sequences, dtype=torch.float64).reshape(-1, data.sequences.shape[-1])
    model.eval()
    opt = torch.optim.LBFGS(
        model.parameters(), max_iter=iterations, history_size=50, line_search_fn="strong_wolfe"
    )

    def closure():
        opt.zero_grad()
        loss = reconstruction_loss(x, model(x))
        loss.backward()
        return loss

    opt.step(closure)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mirror", type=Path, default=ROOT.parent / "shared" / "cmu-mocap")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--epochs", type=int, default=PretrainSettings().epochs)
    ap.add_argument("--factor", type=int, default=10, help="the long run has factor x epochs")
    ap.add_argument("--lbfgs-iterations", type=int, default=2000)
    ap.add_argument(
        "--output", type=Path, default=ROOT / "benchmarks/results/pretrain_convergence.json"
    )
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    data = walking(args.mirror)
    ae = AutoencoderSettings()
    rows = {}
    for label, epochs in (("configured", args.epochs), ("long", args.factor * args.epochs)):
        start = time.perf_counter()
        runs = train_autoencoder_runs(
            data.sequences, ae, PretrainSettings(epochs=epochs, device="cpu"), seeds=args.seeds
        )
        seconds = time.perf_counter() - start
        models = [autoencoder_from_checkpoint(c) for c, _ in runs]
        rows[label] = {
            "epochs": epochs,
            "wall_s": seconds,
            "per_seed_mse": [error_rad2(m, data) for m in models],
            "final_training_loss": [h.epochs[-1]["reconstruction"] for _, h in runs],
        }
        if label == "configured":
            for m in models:
                lbfgs_polish(m, data, args.lbfgs_iterations)
            rows["configured_then_lbfgs"] = {
                "lbfgs_iterations": args.lbfgs_iterations,
                "per_seed_mse": [error_rad2(m, data) for m in models],
            }
    for row in rows.values():
        row["mse"] = sum(row["per_seed_mse"]) / len(row["per_seed_mse"])
    base = rows["configured"]["mse"]
    result = {
        "dataset": {"name": "walking", "sequences": int(data.sequences.shape[0])},
        "seeds": args.seeds,
        "autoencoder": ae.as_dict(),
        "runs": rows,
        "relative_change_long": rows["long"]["mse"] / base - 1,
        "relative_change_lbfgs": rows["configured_then_lbfgs"]["mse"] / base - 1,
    }
    write_json_atomic(args.output, result)
    for label, row in rows.items():
        print(f"{label}: MSE {row['mse']:.3e} rad^2 (per seed {row['per_seed_mse']})")
    print(
        f"long run {result['relative_change_long']:+.1%}, L-BFGS {result['relative_change_lbfgs']:+.1%}"
        f" against the configured run; written to {args.output}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

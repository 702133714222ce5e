"""Hyper-parameter search for VAE-DMP (``vaedmp:`` in the config), on the walking training
data only.

Grid: β (KL weight) x λ (forcing residual) x pre-training learning rate, at the epochs the
cost budget allows (``--epochs PRE FINE``; the workflow trains VAE-DMP for every Table I
training set, so its epochs are capped by the 2-minute budget of the stage, see docs/studies.md),
plus the selected point at AE-DMP's epochs (3000 + 2000) to record what the budget costs.
Everything else is the config's (DMP settings, hidden sizes). Models are trained with
``train_vaedmp_runs`` exactly as the workflow's ``train_vaedmp`` rule; seed 0 (``--seeds``).

Measured per point, all on walking training sequences (the walking dataset's
``eval_trial`` is one of them; no other movement and no held-out trial is loaded):

* ``mse_eval``: Table I's criterion, the VAE-DMP MSE (rad²) of the walking ``eval_trial``
  (``evaluate_vaedmp``), and ``mse_all`` over every demonstration;
* ``coverage_in_sample``: the fraction of (frame, joint) cells of every demonstration whose
  truth lies inside the central 90 % interval of 200 decoded posterior draws
  dec(ỹ + σ ε) (in sample: a calibration check of σ, the model's own uncertainty);
* ``sigma_mean`` (latent σ), ``kl_per_frame``, the final loss terms, wall time.

Selection rule (fixed before the search ran): β buys a calibrated latent variance at the
price of reconstruction, so among the points whose ``mse_eval`` is within 1.5x of the grid's
best, take the one whose in-sample 90 % coverage is closest to 0.9; ties by ``mse_eval``.

    PYTHONPATH=src .venv/bin/python benchmarks/search_vaedmp.py       # benchmarks/results/search_vaedmp.json
    PYTHONPATH=src .venv/bin/python benchmarks/search_vaedmp.py --quick   # smoke test

The JSON is rewritten after every point with ``"complete": false`` until the end.
"""

from __future__ import annotations

import argparse
import itertools
import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("TQDM_DISABLE", "1")

import numpy as np
import torch
import yaml

from aedmp.atomic import write_json_atomic
from aedmp.data.preprocess import load_dataset
from aedmp.experiments.vaedmp import evaluate_vaedmp
from aedmp.models.vaedmp import train_vaedmp_runs, vaedmp_from_checkpoint
from aedmp.settings import AutoencoderSettings, DMPSettings, VAEDMPSettings

REPO = Path(__file__).resolve().parents[1]
FULL_GRID = {
    "beta": [1e-4, 1e-3, 1e-2],
    "lambda_forcing": [1e-8, 1e-7],
    "pretrain_lr": [1e-2, 3e-3],
}
QUICK_GRID = {"beta": [1e-3], "lambda_forcing": [1e-8], "pretrain_lr": [1e-2]}
LONG_EPOCHS = (3000, 2000)
MSE_TOLERANCE = 1.5


def in_sample_coverage(model, dataset, n_draws: int = 200, band: float = 0.9) -> float:
    x = torch.as_tensor(dataset.sequences, dtype=torch.float64)
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        mu, logvar = model.vae.encode(x)
        roll = model.rollout_of_mean(mu, model.forcing_weights)
        sigma = (0.5 * logvar).exp()
        eps = torch.randn((n_draws, *roll.shape), generator=gen, dtype=torch.float64)
        draws = dataset.to_radians(model.vae.decode(roll[None] + sigma[None] * eps).numpy())
    lo, hi = np.quantile(draws, [(1 - band) / 2, (1 + band) / 2], axis=0)
    truth = dataset.radians
    return float(((truth >= lo) & (truth <= hi)).mean())


def measure(dataset, eval_trial, settings, dmp, seeds) -> dict:
    start = time.time()
    runs = train_vaedmp_runs(
        dataset.sequences, AutoencoderSettings(), dmp, settings, seeds=seeds, device="cpu"
    )
    wall = time.time() - start
    per_seed = []
    x = torch.as_tensor(dataset.sequences, dtype=torch.float64)
    for checkpoint, history in runs:
        model = vaedmp_from_checkpoint(checkpoint)
        summary, _ = evaluate_vaedmp(dataset, eval_trial, checkpoint, dmp)
        out = model.reconstruct(x, torch.arange(x.shape[0]))
        mse_all = float(
            ((dataset.to_radians(out["reconstruction"].numpy()) - dataset.radians) ** 2).mean()
        )
        per_seed.append(
            {
                "seed": checkpoint["seed"],
                "mse_eval": summary["mse"],
                "mse_all": mse_all,
                "coverage_in_sample": in_sample_coverage(model, dataset),
                "sigma_mean": float(out["latent_logvar"].mul(0.5).exp().mean()),
                "kl_per_frame": history["finetune"][-1]["kl"] / x.shape[1],
                "final": history["finetune"][-1],
            }
        )
    keys = ("mse_eval", "mse_all", "coverage_in_sample", "sigma_mean", "kl_per_frame")
    return {
        **{k: float(np.mean([p[k] for p in per_seed])) for k in keys},
        "per_seed": per_seed,
        "wall_s": wall,
    }


def select(points: list[dict]) -> dict:
    best = min(p["mse_eval"] for p in points)
    ok = [p for p in points if p["mse_eval"] <= MSE_TOLERANCE * best]
    return min(ok, key=lambda p: (abs(p["coverage_in_sample"] - 0.9), p["mse_eval"]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="config/config.yaml")
    ap.add_argument("--data", default="results/data/walking.npz")
    ap.add_argument("--output", default="benchmarks/results/search_vaedmp.json")
    ap.add_argument("--epochs", type=int, nargs=2, default=None, metavar=("PRE", "FINE"))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-long", action="store_true", help="skip the AE-DMP-epochs point")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    config = yaml.safe_load(Path(args.config).read_text())
    dmp = DMPSettings.from_mapping(config["dmp"])
    defaults = VAEDMPSettings.from_mapping(config.get("vaedmp", {}))
    epochs = args.epochs or (
        [60, 30] if args.quick else [defaults.pretrain_epochs, defaults.finetune_epochs]
    )
    dataset = load_dataset(args.data)
    eval_trial = config["datasets"]["walking"]["eval_trial"]
    grid = QUICK_GRID if args.quick else FULL_GRID
    record = {
        "complete": False,
        "dataset": args.data,
        "n_sequences": int(dataset.sequences.shape[0]),
        "eval_trial": eval_trial,
        "grid": grid,
        "epochs": epochs,
        "seeds": args.seeds,
        "selection": f"within {MSE_TOLERANCE}x of the best mse_eval, in-sample 90% coverage "
        "closest to 0.9",
        "machine": {"platform": platform.platform(), "python": sys.version.split()[0]},
        "points": [],
    }
    for beta, lam, lr in itertools.product(*grid.values()):
        settings = VAEDMPSettings(
            **{
                **defaults.as_dict(),
                "beta": beta,
                "lambda_forcing": lam,
                "pretrain_lr": lr,
                "pretrain_epochs": epochs[0],
                "finetune_epochs": epochs[1],
            }
        )
        point = {"beta": beta, "lambda_forcing": lam, "pretrain_lr": lr, "epochs": list(epochs)}
        point.update(measure(dataset, eval_trial, settings, dmp, args.seeds))
        record["points"].append(point)
        print({k: point[k] for k in ("beta", "lambda_forcing", "pretrain_lr", "mse_eval",
                                     "coverage_in_sample", "sigma_mean", "wall_s")}, flush=True)  # fmt: skip
        write_json_atomic(args.output, record)
    chosen = select(record["points"])
    record["selected"] = {k: chosen[k] for k in ("beta", "lambda_forcing", "pretrain_lr")}
    if not (args.quick or args.no_long):
        settings = VAEDMPSettings(
            **{
                **defaults.as_dict(),
                **record["selected"],
                "pretrain_epochs": LONG_EPOCHS[0],
                "finetune_epochs": LONG_EPOCHS[1],
            }
        )
        long = {**record["selected"], "epochs": list(LONG_EPOCHS)}
        long.update(measure(dataset, eval_trial, settings, dmp, args.seeds))
        record["selected_at_aedmp_epochs"] = long
        print("long", {k: long[k] for k in ("mse_eval", "coverage_in_sample", "wall_s")})
    record["complete"] = True
    write_json_atomic(args.output, record)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Hyper-parameter search for the AE-DMP defaults, measured on the walking training data only.

Grid: masking p of the denoising autoencoder x lambda of eq. 9 x fine-tuning learning
rate. Pre-training (epochs, lr, batch, optimizer) and every DMP setting are the config's;
the autoencoder is pre-trained once per p (it does not depend on lambda or the
fine-tuning lr) and each grid point fine-tunes a copy of it, exactly as the workflow's
``pretrain_autoencoder`` / ``train_aedmp`` rules do (``train_autoencoder_run``,
``train_aedmp_run``).

Criterion: the AE-DMP reconstruction MSE in radians of the walking dataset's
``eval_trial`` (``evaluate_learned_model(..., "aedmp", ...)``, i.e. Table I's protocol).
That trial is one of the training demonstrations: the search uses the walking training
data and nothing else -- never the other movements' evaluation sequences (balance,
kicking, punching, jogging are not even loaded). Also recorded per grid point (not used to
rank): the MSE over all walking demonstrations, the non-integrated model's MSE of the
same autoencoder, the final loss terms and the wall time.

Run (from the repository root):

    .venv/bin/python benchmarks/search_hyperparameters.py                # the real search
    .venv/bin/python benchmarks/search_hyperparameters.py --quick        # smoke test, ~10 s
    .venv/bin/python benchmarks/search_hyperparameters.py --confirm-seeds 1 2 --confirm-top 3
    .venv/bin/python benchmarks/search_hyperparameters.py --masking-p 0.2 0.3 0.4 --lambdas 0 1e-8 \
        --lrs 1e-3 3e-3 --output benchmarks/results/search_edges.json   # a grid's edges

The JSON (``--output``, written atomically) is rewritten after every grid point with
``"complete": false`` until the search ends, so an interrupted run keeps its results.
"""

from __future__ import annotations

import argparse
import itertools
import logging
import os
import platform
import sys
import time
import warnings
from pathlib import Path

os.environ.setdefault("TQDM_DISABLE", "1")  # training loops show tqdm bars; keep the log readable

import numpy as np
import torch
import yaml

from aedmp.atomic import write_json_atomic
from aedmp.data.preprocess import load_dataset
from aedmp.experiments.table1 import evaluate_learned_model
from aedmp.models.training import aedmp_from_checkpoint, train_aedmp_run, train_autoencoder_run
from aedmp.settings import AutoencoderSettings, DMPSettings, FinetuneSettings, PretrainSettings

REPO = Path(__file__).resolve().parents[1]
DATASET = "walking"

FULL_GRID = {
    "masking_p": [0.0, 0.1, 0.2],
    "lambda_forcing": [0.0, 1e-8, 1e-7, 1e-6],
    "finetune_lr": [3e-4, 1e-3],
}
QUICK_GRID = {"masking_p": [0.0, 0.1], "lambda_forcing": [0.0, 1e-7], "finetune_lr": [1e-3]}
QUICK_EPOCHS = {"pretrain_epochs": 60, "finetune_epochs": 30}


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--config",
        default="config/config.yaml",
        help="workflow config (pre-training and DMP settings)",
    )
    ap.add_argument(
        "--output", default="benchmarks/results/search.json", help="JSON results (atomic write)"
    )
    ap.add_argument(
        "--data", default=None, help="walking dataset npz (default: results/data/walking.npz)"
    )
    ap.add_argument(
        "--quick",
        action="store_true",
        help=f"smoke version: grid {QUICK_GRID}, {QUICK_EPOCHS['pretrain_epochs']} pre-training and "
        f"{QUICK_EPOCHS['finetune_epochs']} fine-tuning epochs",
    )
    ap.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the search (default: the config's first seed)",
    )
    ap.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch CPU threads (default 1: the machines are shared)",
    )
    ap.add_argument(
        "--device", default="cpu", help="training device (default cpu, for reproducible numbers)"
    )
    ap.add_argument(
        "--masking-p",
        type=float,
        nargs="+",
        default=None,
        help="override the grid's masking p values",
    )
    ap.add_argument(
        "--lambdas", type=float, nargs="+", default=None, help="override the grid's lambda values"
    )
    ap.add_argument(
        "--lrs",
        type=float,
        nargs="+",
        default=None,
        help="override the grid's fine-tuning lr values",
    )
    ap.add_argument(
        "--confirm-top",
        type=int,
        default=0,
        help="after the search, retrain the N best grid points with --confirm-seeds (default 0: off)",
    )
    ap.add_argument(
        "--confirm-seeds", type=int, nargs="*", default=[], help="seeds for --confirm-top"
    )
    return ap.parse_args(argv)


def resolve(path: str | None, default: str) -> Path:
    p = Path(path or default)
    return p if p.is_absolute() else Path.cwd() / p


def pretrain(dataset, config, p, epochs, seed, device):
    training = {**config["training"], "pretrain_epochs": epochs, "device": device}
    return train_autoencoder_run(
        dataset.sequences,
        AutoencoderSettings(hidden=config["autoencoder"]["hidden"], masking_p=p),
        PretrainSettings.from_training_config(training),
        seed=seed,
    )[0]


def mse_all_demos(dataset, aedmp_ckpt) -> float:
    """AE-DMP MSE (rad^2) over every walking demonstration (recorded, not ranked on)."""
    x = torch.as_tensor(dataset.sequences, dtype=torch.float64)
    out = aedmp_from_checkpoint(aedmp_ckpt).reconstruct(x, torch.arange(x.shape[0]))
    return float(
        ((dataset.to_radians(out["reconstruction"].numpy()) - dataset.radians) ** 2).mean()
    )


def run_point(dataset, eval_trial, config, ae_ckpt, p, lam, lr, epochs, seed, device) -> dict:
    training = {
        **config["training"],
        "finetune_epochs": epochs,
        "finetune_lr": lr,
        "device": device,
    }
    dmp = DMPSettings.from_mapping(config["dmp"])
    t0 = time.perf_counter()
    ckpt, history = train_aedmp_run(
        dataset.sequences,
        ae_ckpt,
        dmp,
        FinetuneSettings.from_training_config(training),
        lambda_forcing=lam,
        eta_sparse=0.0,
        seed=seed,
    )
    train_s = time.perf_counter() - t0
    summary, _ = evaluate_learned_model(dataset, eval_trial, "aedmp", ae_ckpt, ckpt, dmp)
    final = history.epochs[-1] if history.epochs else {}
    return {
        "masking_p": p,
        "lambda_forcing": lam,
        "finetune_lr": lr,
        "seed": seed,
        "mse": summary["mse"],
        "sd": summary["sd"],
        "mse_all_demos": mse_all_demos(dataset, ckpt),
        "final_loss": {k: v for k, v in final.items() if k != "epoch"},
        "loss_after_dmp_pretraining": ckpt["loss_after_dmp_pretraining"],
        "finetune_wall_s": train_s,
        "finite": bool(np.isfinite(summary["mse"])),
    }


def noninteg_mse(dataset, eval_trial, config, ae_ckpt) -> float:
    summary, _ = evaluate_learned_model(
        dataset, eval_trial, "noninteg", ae_ckpt, None, DMPSettings.from_mapping(config["dmp"])
    )
    return summary["mse"]


def table(rows: list[dict]) -> str:
    head = f"{'rank':>4}  {'p':>4}  {'lambda':>7}  {'lr':>7}  {'seed':>4}  {'MSE eval trial (rad^2)':>22}  {'SD':>8}  {'MSE all demos':>13}  {'noninteg AE':>11}"
    lines = [head, "-" * len(head)]
    for i, r in enumerate(rows, 1):
        lines.append(
            f"{i:>4}  {r['masking_p']:>4.2f}  {r['lambda_forcing']:>7.0e}  {r['finetune_lr']:>7.0e}  {r['seed']:>4}  "
            f"{r['mse']:>22.4e}  {r['sd']:>8.2e}  {r['mse_all_demos']:>13.4e}  {r['noninteg_mse_same_ae']:>11.4e}"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    warnings.filterwarnings(
        "ignore", message="Converting a tensor with requires_grad=True to a scalar"
    )

    config_path = resolve(args.config, "config/config.yaml")
    config = yaml.safe_load(config_path.read_text())
    data_path = resolve(args.data, str(REPO / "results" / "data" / f"{DATASET}.npz"))
    if not data_path.exists():
        print(
            f"{data_path} missing: run `snakemake --cores 1 results/data/{DATASET}.npz` first",
            file=sys.stderr,
        )
        return 2
    dataset = load_dataset(data_path)
    if dataset.name != DATASET:
        print(
            f"the search measures on the walking training data only; {data_path} is {dataset.name!r}",
            file=sys.stderr,
        )
        return 2
    eval_trial = config["datasets"][DATASET]["eval_trial"]
    tr = config["training"]
    seed = int(tr["seeds"][0]) if args.seed is None else args.seed
    grid = dict(QUICK_GRID if args.quick else FULL_GRID)
    for key, values in (
        ("masking_p", args.masking_p),
        ("lambda_forcing", args.lambdas),
        ("finetune_lr", args.lrs),
    ):
        if values:
            grid[key] = values
    pre_epochs = QUICK_EPOCHS["pretrain_epochs"] if args.quick else int(tr["pretrain_epochs"])
    fine_epochs = QUICK_EPOCHS["finetune_epochs"] if args.quick else int(tr["finetune_epochs"])
    output = resolve(args.output, "benchmarks/results/search.json")

    record = {
        "description": "AE-DMP hyper-parameter search on the walking training data (criterion: AE-DMP MSE in rad^2 of "
        "the walking eval trial, a training demonstration, as Table I)",
        "complete": False,
        "quick": args.quick,
        "dataset": str(data_path),
        "eval_trial": eval_trial,
        "n_demonstrations": int(dataset.sequences.shape[0]),
        "trials": sorted(set(dataset.sequence_trials)),
        "grid": grid,
        "seed": seed,
        "fixed": {
            "pretrain_epochs": pre_epochs,
            "pretrain_lr": float(tr["pretrain_lr"]),
            "pretrain_batch": int(tr["pretrain_batch"]),
            "finetune_epochs": fine_epochs,
            "optimizer": tr["optimizer"],
            "hidden": config["autoencoder"]["hidden"],
            "eta_sparse": 0.0,
            # The reading of eq. 9 the grid was searched under (docs/studies.md).
            "finetune_masking": bool(tr.get("finetune_masking", True)),
            "precision": tr.get("precision", "float64"),
            **DMPSettings.from_mapping(config["dmp"]).as_dict(),
        },
        "config": str(config_path),
        "config_defaults_at_run": {
            "masking_p": config["autoencoder"]["masking_p"],
            "lambda_forcing": tr["lambda_forcing"],
            "finetune_lr": tr["finetune_lr"],
        },
        "environment": {
            "torch": torch.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
            "threads": args.threads,
            "device": args.device,
            "cpu_count": os.cpu_count(),
            "loadavg_start": os.getloadavg(),
        },
        "pretrain_wall_s": {},
        "results": [],
    }
    n_points = len(grid["masking_p"]) * len(grid["lambda_forcing"]) * len(grid["finetune_lr"])
    print(
        f"search: {n_points} grid points on {dataset.sequences.shape[0]} walking demonstrations, eval trial {eval_trial}, "
        f"seed {seed}, {pre_epochs} pre-training / {fine_epochs} fine-tuning epochs, {args.threads} thread(s)",
        flush=True,
    )
    t_start = time.perf_counter()
    ae_by_p = {}
    for p in grid["masking_p"]:
        t0 = time.perf_counter()
        ae_by_p[p] = pretrain(dataset, config, p, pre_epochs, seed, args.device)
        record["pretrain_wall_s"][str(p)] = time.perf_counter() - t0
        ni = noninteg_mse(dataset, eval_trial, config, ae_by_p[p])
        print(
            f"  pre-trained p={p}: {record['pretrain_wall_s'][str(p)]:.1f} s, non-integrated MSE {ni:.4e}",
            flush=True,
        )
        for lam, lr in itertools.product(grid["lambda_forcing"], grid["finetune_lr"]):
            r = run_point(
                dataset, eval_trial, config, ae_by_p[p], p, lam, lr, fine_epochs, seed, args.device
            )
            r["noninteg_mse_same_ae"] = ni
            record["results"].append(r)
            print(
                f"    p={p} lambda={lam:.0e} lr={lr:.0e}: MSE {r['mse']:.4e} ± {r['sd']:.2e} "
                f"({r['finetune_wall_s']:.1f} s)",
                flush=True,
            )
            write_json_atomic(output, record)

    ranked = sorted(record["results"], key=lambda r: (not r["finite"], r["mse"]))
    for i, r in enumerate(ranked, 1):
        r["rank"] = i
    record["results"] = ranked
    best = ranked[0]
    # The arg-min of the criterion, not a recommendation by itself: reconstruction MSE cannot
    # reward the forcing term of eq. 9, so lambda = 0 (the aedmp_nolambda ablation) tends to win.
    record["best_by_criterion"] = {
        "autoencoder.masking_p": best["masking_p"],
        "training.lambda_forcing": best["lambda_forcing"],
        "training.finetune_lr": best["finetune_lr"],
    }
    if best["lambda_forcing"] == 0.0:
        record["note"] = (
            "the best point has lambda = 0, i.e. AE-DMP without the forcing term (the Fig 4a ablation); "
            "compare the positive lambdas' MSE against the seed spread before choosing a default"
        )

    if args.confirm_top and args.confirm_seeds:
        confirm = []
        for r in ranked[: args.confirm_top]:
            mses = [r["mse"]]
            for s in args.confirm_seeds:
                ae = pretrain(dataset, config, r["masking_p"], pre_epochs, s, args.device)
                c = run_point(
                    dataset,
                    eval_trial,
                    config,
                    ae,
                    r["masking_p"],
                    r["lambda_forcing"],
                    r["finetune_lr"],
                    fine_epochs,
                    s,
                    args.device,
                )
                mses.append(c["mse"])
                print(
                    f"  confirm p={r['masking_p']} lambda={r['lambda_forcing']:.0e} lr={r['finetune_lr']:.0e} "
                    f"seed {s}: MSE {c['mse']:.4e}",
                    flush=True,
                )
            confirm.append(
                {
                    "masking_p": r["masking_p"],
                    "lambda_forcing": r["lambda_forcing"],
                    "finetune_lr": r["finetune_lr"],
                    "seeds": [seed, *args.confirm_seeds],
                    "mse_per_seed": mses,
                    "mse_mean": float(np.mean(mses)),
                    "mse_sd_over_seeds": float(np.std(mses, ddof=1)) if len(mses) > 1 else 0.0,
                }
            )
        record["confirmation"] = sorted(confirm, key=lambda c: c["mse_mean"])

    record["wall_s"] = time.perf_counter() - t_start
    record["environment"]["loadavg_end"] = os.getloadavg()
    record["complete"] = True
    write_json_atomic(output, record)

    print()
    print(table(ranked))
    if record.get("confirmation"):
        print("\nconfirmation over seeds (mean MSE of the eval trial):")
        for c in record["confirmation"]:
            print(
                f"  p={c['masking_p']} lambda={c['lambda_forcing']:.0e} lr={c['finetune_lr']:.0e}: "
                f"{c['mse_mean']:.4e} ± {c['mse_sd_over_seeds']:.1e} (seeds {c['seeds']}: "
                + ", ".join(f"{m:.3e}" for m in c["mse_per_seed"])
                + ")"
            )
    print(
        f"\nbest: p={best['masking_p']}, lambda={best['lambda_forcing']:.0e}, lr={best['finetune_lr']:.0e} "
        f"(MSE {best['mse']:.4e}); total {record['wall_s']:.0f} s; written {output}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

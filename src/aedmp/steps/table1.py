"""Workflow steps of stage 4-6: baselines, training, Table I."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.steps import params_of, save_arrays

log = logging.getLogger("aedmp")


def _dmp_kwargs(p: dict) -> dict:
    return {k: p[k] for k in ("n_kernels", "alpha_z", "forcing", "ridge")}


def _reference_dataset(job: SimpleNamespace):
    """The walking dataset under the ``walking_model`` protocol (input ``reference``), else None."""
    from aedmp.data.preprocess import load_dataset

    return load_dataset(job.input.reference) if "reference" in job.input.keys() else None


def _write_baseline(job: SimpleNamespace, model: str, seed_note: str, evaluate) -> None:
    """Shared body of the baselines: evaluate on the dataset's eval trial, record, write."""
    from aedmp.data.preprocess import load_dataset

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    summary, arrays = evaluate(dataset, p)
    summary.update(
        {
            "model": model,
            "dataset": dataset.name,
            "eval_trial": p["eval_trial"],
            "seeds": [],
            "seed_note": seed_note,
            "settings": p,
            "trials_used": dataset.meta.get("trials_used"),
            "trials_skipped": dataset.meta.get("trials_skipped"),
        }
    )
    log.info("%s %s: MSE %.3g ± %.3g rad^2", model, dataset.name, summary["mse"], summary["sd"])
    save_arrays(job.output.predictions, arrays)
    write_json_atomic(job.output.metrics, summary)


def baseline_dmp(job: SimpleNamespace) -> None:
    from aedmp.experiments.table1 import evaluate_joint_dmp

    _write_baseline(
        job,
        "dmp",
        "deterministic (no random draws)",
        lambda dataset, p: evaluate_joint_dmp(dataset, p["eval_trial"], **_dmp_kwargs(p)),
    )


def baseline_pca_dmp(job: SimpleNamespace) -> None:
    from aedmp.experiments.table1 import evaluate_pca_dmp

    _write_baseline(
        job,
        "pca_dmp",
        "deterministic (SVD, sign-fixed)",
        lambda dataset, p: evaluate_pca_dmp(
            dataset,
            p["eval_trial"],
            n_components=p["n_components"],
            reference=_reference_dataset(job),
            **_dmp_kwargs(p),
        ),
    )


def aggregate_seeds(job: SimpleNamespace) -> None:
    from aedmp.experiments.table1 import aggregate_seeds as combine

    per_seed = [json.loads(Path(f).read_text()) for f in job.input.metrics]
    write_json_atomic(job.output[0], combine(per_seed))


def table1(job: SimpleNamespace) -> None:
    from aedmp.atomic import write_text_atomic
    from aedmp.experiments import paper
    from aedmp.experiments.table1 import rows_to_csv, rows_to_latex, rows_to_markdown, table1_rows

    p = params_of(job)
    availability = json.loads(Path(job.input.availability).read_text())["datasets"]
    metrics = {}
    for path in job.input.metrics:
        m = json.loads(Path(path).read_text())
        metrics[(m["dataset"], m["model"])] = m
    rows = table1_rows(metrics, p["movements"], p["models"], availability)
    write_text_atomic(job.output.csv, rows_to_csv(rows))
    write_text_atomic(job.output.md, rows_to_markdown(rows))
    write_text_atomic(job.output.tex, rows_to_latex(rows))
    walk = metrics.get(("walking", "aedmp"))
    write_json_atomic(
        job.output.walking,
        {
            "claim": "III-B: AE-DMP on walking, MSE in joint space",
            "paper_mse": paper.WALKING_IIIB[0],
            "paper_sd": paper.WALKING_IIIB[1],
            "mse": walk["mse"] if walk else None,
            "sd": walk["sd"] if walk else None,
            "seed_spread": walk.get("seed_spread") if walk else None,
            "seeds": walk.get("seeds") if walk else [],
            "eval_trial": walk.get("eval_trial") if walk else None,
        },
    )


# ---------------------------------------------------------------------------- training


def _write_history(path: str, history, extra: dict) -> None:
    write_json_atomic(path, {**extra, "epochs": history.epochs})


def pretrain_autoencoder(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import load_dataset
    from aedmp.models.training import save_checkpoint, train_autoencoder_run

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    checkpoint, history = train_autoencoder_run(
        dataset.sequences,
        hidden=p["hidden"],
        masking_p=p["masking_p"],
        epochs=p["epochs"],
        lr=p["lr"],
        batch=p["batch"],
        optimizer=p["optimizer"],
        seed=p["seed"],
        device=p["device"],
    )
    # History first, checkpoint last: the checkpoint is what downstream rules consume.
    _write_history(
        job.output.history, history, {"dataset": dataset.name, "seed": p["seed"], "settings": p}
    )
    save_checkpoint(job.output.model, checkpoint)


def train_aedmp(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import load_dataset
    from aedmp.models.training import load_checkpoint, save_checkpoint, train_aedmp_run

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    checkpoint, history = train_aedmp_run(
        dataset.sequences,
        load_checkpoint(job.input.autoencoder),
        lambda_forcing=p["lambda_forcing"],
        eta_sparse=p["eta_sparse"],
        n_kernels=p["n_kernels"],
        alpha_z=p["alpha_z"],
        forcing=p["forcing"],
        ridge=p["ridge"],
        epochs=p["epochs"],
        lr=p["lr"],
        optimizer=p["optimizer"],
        seed=p["seed"],
        device=p["device"],
    )
    checkpoint["sequence_trials"] = list(dataset.sequence_trials)
    _write_history(
        job.output.history, history, {"dataset": dataset.name, "seed": p["seed"], "settings": p}
    )
    save_checkpoint(job.output.model, checkpoint)


def evaluate_learned_model(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import load_dataset
    from aedmp.experiments.table1 import evaluate_learned_model as evaluate
    from aedmp.models.training import load_checkpoint

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    aedmp_ckpt = load_checkpoint(job.input.model) if "model" in job.input.keys() else None
    summary, arrays = evaluate(
        dataset,
        p["eval_trial"],
        p["model"],
        load_checkpoint(job.input.autoencoder),
        aedmp_ckpt,
        reference=_reference_dataset(job),
        **_dmp_kwargs(p),
    )
    summary.update(
        {
            "model": p["model"],
            "dataset": dataset.name,
            "eval_trial": p["eval_trial"],
            "seed": p["seed"],
            "protocol": p["protocol"],
            "settings": p,
            "trials_used": dataset.meta.get("trials_used"),
            "trials_skipped": dataset.meta.get("trials_skipped"),
        }
    )
    log.info(
        "%s %s seed %d: MSE %.3g ± %.3g rad^2",
        p["model"],
        dataset.name,
        p["seed"],
        summary["mse"],
        summary["sd"],
    )
    save_arrays(job.output.predictions, arrays)
    write_json_atomic(job.output.metrics, summary)

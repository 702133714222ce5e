"""Workflow steps of stage 4: the baselines of Table I that learn no network (DMP, PCA-DMP)."""

from __future__ import annotations

from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.data.preprocess import load_dataset
from aedmp.settings import DMPSettings
from aedmp.steps import log, params_of, reference_dataset, save_arrays


def _write_baseline(job: SimpleNamespace, model: str, seed_note: str, evaluate) -> None:
    """Shared body of the baselines: evaluate on the dataset's eval trial, record, write."""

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
        lambda dataset, p: evaluate_joint_dmp(
            dataset, p["eval_trial"], DMPSettings.from_mapping(p["dmp"])
        ),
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
            DMPSettings.from_mapping(p["dmp"]),
            n_components=p["n_components"],
            reference=reference_dataset(job),
        ),
    )

"""Workflow steps of stage 4: the baselines of Table I that learn no network (DMP, PCA-DMP)."""

from __future__ import annotations

from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.data.preprocess import load_dataset
from aedmp.settings import DMPSettings
from aedmp.steps import log, params_of, reference_dataset, save_arrays


def _write_baseline(job: SimpleNamespace, model: str, seed_note: str, evaluate, **options) -> None:
    """Shared body of the baselines: ``evaluate(dataset, eval_trial, dmp, **options)`` on
    the dataset's eval trial, record, write."""
    p = params_of(job)
    dataset = load_dataset(job.input.data)
    dmp = DMPSettings.from_mapping(p["dmp"])
    summary, arrays = evaluate(dataset, p["eval_trial"], dmp, **options)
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

    _write_baseline(job, "dmp", "deterministic (no random draws)", evaluate_joint_dmp)


def baseline_pca_dmp(job: SimpleNamespace) -> None:
    from aedmp.experiments.table1 import evaluate_pca_dmp

    n_components, reference = params_of(job)["n_components"], reference_dataset(job)
    options = {"n_components": n_components, "reference": reference}
    _write_baseline(job, "pca_dmp", "deterministic (SVD, sign-fixed)", evaluate_pca_dmp, **options)

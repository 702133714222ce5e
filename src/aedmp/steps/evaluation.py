"""Workflow steps of stage 6: Table I (evaluation of the learned models, every seed and their aggregate; the table)."""

from __future__ import annotations

from types import SimpleNamespace

from aedmp.atomic import write_json_atomic, write_text_atomic
from aedmp.data.preprocess import load_dataset
from aedmp.settings import DMPSettings
from aedmp.steps import load_json, load_json_by, log, params_of, reference_dataset, save_arrays


def evaluate_learned_model(job: SimpleNamespace) -> None:
    """Each seed's model on the evaluation trial (metrics and predictions per seed), then
    the seeds' aggregate (mean, SD and spread over seeds)."""
    from aedmp.experiments.table1 import aggregate_seeds
    from aedmp.experiments.table1 import evaluate_learned_model as evaluate
    from aedmp.models.model_file import load_model_file

    p = params_of(job)
    seeds = p["seeds"]
    dataset = load_dataset(job.input.data)
    reference = reference_dataset(job)
    autoencoders = list(job.input.autoencoders)
    models = list(job.input.models) if "models" in job.input.keys() else [None] * len(seeds)
    outputs = list(job.output.metrics), list(job.output.predictions)
    if not len(autoencoders) == len(models) == len(outputs[0]) == len(outputs[1]) == len(seeds):
        raise ValueError(
            f"{len(autoencoders)} autoencoders and {len(models)} models for seeds {seeds}"
        )
    per_seed = []
    for seed, ae_path, model_path, metrics_path, predictions_path in zip(
        seeds, autoencoders, models, *outputs
    ):
        summary, arrays = evaluate(
            dataset,
            p["eval_trial"],
            p["model"],
            load_model_file(ae_path),
            load_model_file(model_path) if model_path is not None else None,
            DMPSettings.from_mapping(p["dmp"]),
            reference=reference,
        )
        summary.update(
            {
                "model": p["model"],
                "dataset": dataset.name,
                "eval_trial": p["eval_trial"],
                "seed": seed,
                "protocol": p["protocol"],
                "settings": {k: v for k, v in p.items() if k != "seeds"} | {"seed": seed},
                "trials_used": dataset.meta.get("trials_used"),
                "trials_skipped": dataset.meta.get("trials_skipped"),
            }
        )
        message = "%s %s seed %d: MSE %.3g ± %.3g rad^2"
        log.info(message, p["model"], dataset.name, seed, summary["mse"], summary["sd"])
        save_arrays(predictions_path, arrays)
        write_json_atomic(metrics_path, summary)
        per_seed.append(summary)
    write_json_atomic(job.output.summary, aggregate_seeds(per_seed))


def table1(job: SimpleNamespace) -> None:
    from aedmp.experiments import paper
    from aedmp.experiments import table1 as experiment

    p = params_of(job)
    availability = load_json(job.input.availability)["datasets"]
    metrics = load_json_by(job.input.metrics, "dataset", "model")
    rows = experiment.table1_rows(
        metrics, experiment.table1_columns(p["movements"]), p["models"], availability
    )
    write_text_atomic(job.output.csv, experiment.rows_to_csv(rows))
    write_text_atomic(job.output.md, experiment.rows_to_markdown(rows))
    write_text_atomic(job.output.tex, experiment.rows_to_latex(rows))
    # III-B's walking number: the AE-DMP trained on every walking sequence (per_movement).
    iiib = load_json(job.input.iiib)
    walk = iiib["models"]["aedmp"]
    write_json_atomic(
        job.output.walking,
        {
            "claim": "III-B: AE-DMP on walking (trained on every walking sequence), MSE in joint space",
            "paper_mse": paper.WALKING_IIIB[0],
            "paper_sd": paper.WALKING_IIIB[1],
            **{k: walk[k] for k in ("mse", "sd", "seed_spread", "seeds", "train_sequences")},
            "eval_trial": iiib["eval_trial"],
        },
    )

"""The body of every Snakemake rule: thin functions from (inputs, outputs, params) to files.

Each rule's script in ``workflow/scripts/`` is two lines that hand the ``snakemake``
object to :func:`run_step` with one of the step functions below. Steps read only what the
rule declares, take every setting from ``params`` and write every output atomically.
"""

from __future__ import annotations

import contextlib
import json
import logging
import sys
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Callable

from aedmp.atomic import write_json_atomic

log = logging.getLogger("aedmp")


def run_step(smk: Any, step: Callable[[SimpleNamespace], None]) -> None:
    """Run ``step`` with the rule's input/output/params/wildcards, logging to its ``log:``.

    stdout, stderr and the ``aedmp`` logger all go to the rule's log file, so training
    progress and per-epoch losses end up there.
    """
    job = SimpleNamespace(
        input=smk.input,
        output=smk.output,
        params=smk.params,
        wildcards=smk.wildcards,
        threads=smk.threads,
        log=smk.log,
    )
    log_path = Path(smk.log[0]) if len(smk.log) else None
    if log_path is None:
        step(job)
        return
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "w", buffering=1) as fh, contextlib.redirect_stdout(fh), contextlib.redirect_stderr(fh):
        handler = logging.StreamHandler(fh)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        root = logging.getLogger()
        root.addHandler(handler)
        root.setLevel(logging.INFO)
        start = time.time()
        try:
            step(job)
        except BaseException:
            log.exception("step %s failed", step.__name__)
            raise
        finally:
            log.info("step %s finished in %.1f s", step.__name__, time.time() - start)
            root.removeHandler(handler)


def _params(job: SimpleNamespace) -> dict:
    return dict(job.params.items())


# ---------------------------------------------------------------------------- data


def download_trial(job: SimpleNamespace) -> None:
    from aedmp.data.download import download_trial_to
    from aedmp.data.manifest import asf_file_name, split_trial_id, subject_dir_name

    p = _params(job)
    subject, _ = split_trial_id(job.wildcards.trial)
    folder = Path(p["resources_dir"]) / "subjects" / subject_dir_name(subject)
    status = download_trial_to(
        subject, job.wildcards.trial,
        amc_out=folder / f"{job.wildcards.trial}.amc",
        asf_out=folder / asf_file_name(subject),
        status_out=job.output.status,
        # The rule's params carry the already-resolved source and skip flag (so that a
        # change of either reruns the download); don't let the environment apply twice.
        source=p["source"], manifest_path=p["manifest"], skip_unavailable=p["skip_unavailable"],
        timeout=p["timeout_s"], retries=p["retries"], env={},
    )
    log.info("trial %s: %s", job.wildcards.trial, status.get("status"))


def data_availability(job: SimpleNamespace) -> None:
    """Summarise the per-trial status files into which datasets can be built/evaluated."""
    status = {}
    for path in job.input.status:
        entry = json.loads(Path(path).read_text())
        status[entry["trial"]] = entry
    datasets = {}
    for name, spec in job.params.datasets.items():
        used = [t for t in spec["trials"] if status[t]["status"] == "ok"]
        skipped = [t for t in spec["trials"] if status[t]["status"] != "ok"]
        datasets[name] = {
            "trials_used": used,
            "trials_skipped": skipped,
            "eval_trial": spec["eval_trial"],
            "evaluable": spec["eval_trial"] in used,
        }
        if skipped:
            log.warning("dataset %s: skipped unavailable trials %s", name, skipped)
    write_json_atomic(job.output[0], {"datasets": datasets, "trials": status})


def preprocess_dataset(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import SegmentationSettings, build_dataset, save_dataset

    p = _params(job)
    triples, skipped = [], []
    for trial, status_path in zip(p["trials"], job.input.status):
        entry = json.loads(Path(status_path).read_text())
        if entry["status"] != "ok":
            skipped.append({"trial": trial, "reason": entry.get("reason", entry["status"])})
            continue
        triples.append((trial, Path(entry["asf"]), Path(entry["amc"])))
    settings = SegmentationSettings(
        frames=p["frames"],
        segmentation=p["segmentation"],
        window_frames=p["window_frames"],
        start_frame=p["start_frame"],
        segments_per_trial=p["segments_per_trial"],
    )
    dataset = build_dataset(job.wildcards.dataset, triples, settings, p["variance_threshold"], skipped)
    log.info("dataset %s: %d sequences x %d frames x %d channels; dropped %s; skipped %s",
             dataset.name, *dataset.sequences.shape, list(dataset.meta["dropped_low_variance_channels"]),
             [s["trial"] for s in skipped])
    save_dataset(dataset, job.output.npz, job.output.meta)


# ---------------------------------------------------------------------------- Table I


def _save_predictions(path: str, arrays: dict) -> None:
    import numpy as np

    from aedmp.atomic import atomic_path

    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **{k: np.asarray(v) for k, v in arrays.items()})


def _dmp_kwargs(p: dict) -> dict:
    return {k: p[k] for k in ("n_kernels", "alpha_z", "forcing", "ridge")}


def baseline_dmp(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import load_dataset
    from aedmp.experiments.table1 import evaluate_joint_dmp

    p = _params(job)
    dataset = load_dataset(job.input.data)
    summary, arrays = evaluate_joint_dmp(dataset, p["eval_trial"], **_dmp_kwargs(p))
    summary.update({"model": "dmp", "dataset": dataset.name, "eval_trial": p["eval_trial"], "seeds": [],
                    "seed_note": "deterministic (no random draws)", "settings": p,
                    "trials_used": dataset.meta.get("trials_used"), "trials_skipped": dataset.meta.get("trials_skipped")})
    log.info("DMP %s: MSE %.3g ± %.3g rad^2", dataset.name, summary["mse"], summary["sd"])
    _save_predictions(job.output.predictions, arrays)
    write_json_atomic(job.output.metrics, summary)


def baseline_pca_dmp(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import load_dataset
    from aedmp.experiments.table1 import evaluate_pca_dmp

    p = _params(job)
    dataset = load_dataset(job.input.data)
    summary, arrays = evaluate_pca_dmp(dataset, p["eval_trial"], n_components=p["n_components"], **_dmp_kwargs(p))
    summary.update({"model": "pca_dmp", "dataset": dataset.name, "eval_trial": p["eval_trial"], "seeds": [],
                    "seed_note": "deterministic (SVD, sign-fixed)", "settings": p,
                    "trials_used": dataset.meta.get("trials_used"), "trials_skipped": dataset.meta.get("trials_skipped")})
    log.info("PCA-DMP %s: MSE %.3g ± %.3g rad^2", dataset.name, summary["mse"], summary["sd"])
    _save_predictions(job.output.predictions, arrays)
    write_json_atomic(job.output.metrics, summary)


def aggregate_seeds(job: SimpleNamespace) -> None:
    from aedmp.experiments.table1 import aggregate_seeds as combine

    per_seed = [json.loads(Path(f).read_text()) for f in job.input.metrics]
    write_json_atomic(job.output[0], combine(per_seed))


def table1(job: SimpleNamespace) -> None:
    from aedmp.atomic import write_text_atomic
    from aedmp.experiments import paper
    from aedmp.experiments.table1 import rows_to_csv, rows_to_latex, rows_to_markdown, table1_rows

    p = _params(job)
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
    write_json_atomic(job.output.walking, {
        "claim": "III-B: AE-DMP on walking, MSE in joint space",
        "paper_mse": paper.WALKING_IIIB[0], "paper_sd": paper.WALKING_IIIB[1],
        "mse": walk["mse"] if walk else None, "sd": walk["sd"] if walk else None,
        "seed_spread": walk.get("seed_spread") if walk else None, "seeds": walk.get("seeds") if walk else [],
        "eval_trial": walk.get("eval_trial") if walk else None,
    })


# ---------------------------------------------------------------------------- training


def _write_history(path: str, history, extra: dict) -> None:
    write_json_atomic(path, {**extra, "epochs": history.epochs})


def pretrain_autoencoder(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import load_dataset
    from aedmp.models.training import save_checkpoint, train_autoencoder_run

    p = _params(job)
    dataset = load_dataset(job.input.data)
    checkpoint, history = train_autoencoder_run(
        dataset.sequences, hidden=p["hidden"], masking_p=p["masking_p"], epochs=p["epochs"], lr=p["lr"],
        batch=p["batch"], optimizer=p["optimizer"], seed=p["seed"], device=p["device"])
    # History first, checkpoint last: the checkpoint is what downstream rules consume.
    _write_history(job.output.history, history, {"dataset": dataset.name, "seed": p["seed"], "settings": p})
    save_checkpoint(job.output.model, checkpoint)


def train_aedmp(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import load_dataset
    from aedmp.models.training import load_checkpoint, save_checkpoint, train_aedmp_run

    p = _params(job)
    dataset = load_dataset(job.input.data)
    checkpoint, history = train_aedmp_run(
        dataset.sequences, load_checkpoint(job.input.autoencoder), lambda_forcing=p["lambda_forcing"],
        eta_sparse=p["eta_sparse"], n_kernels=p["n_kernels"], alpha_z=p["alpha_z"], forcing=p["forcing"],
        ridge=p["ridge"], epochs=p["epochs"], lr=p["lr"], optimizer=p["optimizer"], seed=p["seed"], device=p["device"])
    checkpoint["sequence_trials"] = list(dataset.sequence_trials)
    _write_history(job.output.history, history, {"dataset": dataset.name, "seed": p["seed"], "settings": p})
    save_checkpoint(job.output.model, checkpoint)


def evaluate_learned_model(job: SimpleNamespace) -> None:
    from aedmp.data.preprocess import load_dataset
    from aedmp.experiments.table1 import evaluate_learned_model as evaluate
    from aedmp.models.training import load_checkpoint

    p = _params(job)
    dataset = load_dataset(job.input.data)
    aedmp_ckpt = load_checkpoint(job.input.model) if "model" in job.input.keys() else None
    summary, arrays = evaluate(dataset, p["eval_trial"], p["model"], load_checkpoint(job.input.autoencoder), aedmp_ckpt,
                               **_dmp_kwargs(p))
    summary.update({"model": p["model"], "dataset": dataset.name, "eval_trial": p["eval_trial"], "seed": p["seed"],
                    "settings": p, "trials_used": dataset.meta.get("trials_used"),
                    "trials_skipped": dataset.meta.get("trials_skipped")})
    log.info("%s %s seed %d: MSE %.3g ± %.3g rad^2", p["model"], dataset.name, p["seed"], summary["mse"], summary["sd"])
    _save_predictions(job.output.predictions, arrays)
    write_json_atomic(job.output.metrics, summary)


def calibrate_segmentation(job: SimpleNamespace) -> None:
    from aedmp.atomic import write_text_atomic
    from aedmp.experiments.calibration import calibrate_segmentation as calibrate, calibration_markdown

    p = _params(job)
    trials = {}
    for movement, status_path in zip(p["movements"], job.input.status):
        entry = json.loads(Path(status_path).read_text())
        if entry["status"] == "ok":
            trials[movement] = (entry["trial"], entry["asf"], entry["amc"])
    result = calibrate(trials, p["candidates"], frames=p["frames"], n_kernels=p["n_kernels"], alpha_z=p["alpha_z"],
                       forcing=p["forcing"], ridge=p["ridge"], variance_threshold=p["variance_threshold"])
    result["configured"] = p["configured"]
    result["configured_is_closest"] = bool(result["closest"]) and all(
        result["closest"].get(k) == v for k, v in p["configured"].items() if k in result["closest"])
    if not result["configured_is_closest"]:
        log.warning("configured protocol %s is not the closest to the paper's DMP row (%s)", p["configured"], result["closest"])
    write_text_atomic(job.output.md, calibration_markdown(result, p["configured"]))
    write_json_atomic(job.output.json, result)

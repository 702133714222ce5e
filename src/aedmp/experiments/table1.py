"""Table I: model error per movement (paper III-B).

Protocol (config ``table1_protocol``). III-B trains "using a walking motion … After that,
additional results of 5 subjects with 1 sequence for every movement are evaluated", which
reads two ways:

* ``per_movement`` (default): every model of a movement is trained on that movement's
  dataset (all its available trials, one 70-frame sequence each) and evaluated on the
  sequence of the dataset's ``eval_trial``. Since a DMP has one weight set per
  demonstration, the evaluated sequence is one of the demonstrations: Table I measures
  how well each model *represents* a movement (its "model error", the table's caption),
  which is why the non-walking columns can be compared with walking's at all. We take
  this reading because a walking-trained 5-unit autoencoder cannot represent a kick or a
  punch it never saw (its error would measure the autoencoder's generalisation, not the
  DMP integration Table I is about).
* ``walking_model``: the models trained on walking serve every movement: the movement's
  sequence is normalised with walking's map, encoded by the walking autoencoder (AE-DMP:
  its jointly trained encoder and decoder), a DMP is fitted to it in the latent space by
  least squares (the DMP pre-training of AE-DMP, since the model has no weights for an
  unseen demonstration) and the rollout is decoded; PCA is fitted on walking's frames.

Errors are mapped back to radians before they are measured.

Time: every sequence is treated as one movement of unit duration, dt = 1 / (F − 1), τ = 1
(DMP settings are shared by every model, as the paper: "all the three model use the same
parameters for DMP").
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from aedmp.data.preprocess import Dataset
from aedmp.dmp import DMP, DMPSettings
from aedmp.experiments import paper
from aedmp.experiments.metrics import error_summary, mean_sd
from aedmp.tables import csv_table, latex_table, markdown_table, number_cell


def sequence_dt(n_frames: int) -> float:
    """Time step of a unit-duration sequence of ``n_frames`` frames."""
    return 1.0 / (n_frames - 1)


def fit_rollout_dmp(sequences: np.ndarray, dmp: DMPSettings) -> np.ndarray:
    """One DMP per sequence and channel: fit to (N, T, D) and roll out (N, T, D)."""
    estimator = DMP(**dmp.as_dict())
    return estimator.fit(sequences, sequence_dt(sequences.shape[1])).predict()


def evaluation(dataset: Dataset, idx: np.ndarray, pred_rad: np.ndarray, **arrays) -> tuple:
    """(error summary, arrays) of a prediction (N, T, D) in radians of the sequences ``idx``
    of ``dataset``: the evaluate functions' common result; ``arrays`` adds to the truth and
    the prediction (radians)."""
    truth = dataset.radians[idx]
    summary = error_summary(truth, pred_rad, dataset.channels)
    return summary, {"truth_rad": truth, "prediction_rad": pred_rad, **arrays}


def evaluated_input(dataset: Dataset, eval_trial: str, reference: Dataset | None) -> tuple:
    """(sequence indices of ``eval_trial``, the dataset whose normalisation the models run
    in (``reference`` or ``dataset``), those sequences in it as a float64 tensor (N, T, D))."""
    import torch

    idx = dataset.sequences_of(eval_trial)
    space = reference or dataset
    return (
        idx,
        space,
        torch.as_tensor(space.to_normalised(dataset.radians[idx]), dtype=torch.float64),
    )


def evaluate_joint_dmp(dataset: Dataset, eval_trial: str, dmp: DMPSettings) -> tuple[dict, dict]:
    """The plain DMP baseline: a DMP per channel of the normalised joint-space sequence."""
    idx = dataset.sequences_of(eval_trial)
    return evaluation(
        dataset, idx, dataset.to_radians(fit_rollout_dmp(dataset.sequences[idx], dmp))
    )


def evaluate_pca_dmp(
    dataset: Dataset,
    eval_trial: str,
    dmp: DMPSettings,
    *,
    n_components: int,
    reference: Dataset | None = None,
) -> tuple[dict, dict]:
    """PCA-DMP: PCA fitted on every frame of the dataset (or of ``reference``, the
    ``walking_model`` protocol, in whose normalisation everything then runs), a DMP per
    component of the evaluated sequence's scores, rolled out and mapped back to joint space."""
    from aedmp.models.pca import PCA  # here, so that only the PCA-DMP rule depends on it

    space = reference or dataset
    frames = space.sequences.reshape(-1, space.sequences.shape[-1])
    pca = PCA(n_components).fit(frames)
    idx = dataset.sequences_of(eval_trial)
    scores = pca.transform(space.to_normalised(dataset.radians[idx]))
    pred_scores = fit_rollout_dmp(scores, dmp)
    pred = space.to_radians(pca.inverse_transform(pred_scores))
    summary, arrays = evaluation(dataset, idx, pred, latent=scores, latent_rollout=pred_scores)
    summary["pca_explained_variance_ratio"] = pca.explained_variance_ratio_.tolist()
    return summary, arrays


def evaluate_learned_model(
    dataset: Dataset,
    eval_trial: str,
    model: str,
    ae_checkpoint: dict,
    aedmp_checkpoint: dict | None,
    dmp: DMPSettings,
    *,
    reference: Dataset | None = None,
) -> tuple[dict, dict]:
    """AE-DMP (``aedmp``, ``aedmp_nolambda``: the trained model's own rollout of the
    evaluated demonstration) or the non-integrated model (``noninteg``: least-squares DMP
    in the latent space of the autoencoder trained alone), decoded and mapped to radians.

    With ``reference`` (the ``walking_model`` protocol: the checkpoints were trained on
    ``reference``), the sequence is mapped into the reference's normalisation and the
    AE-DMP's DMP weights are fitted to it by least squares, as for the non-integrated model."""
    import torch

    from aedmp.models.aedmp import non_integrated_reconstruction
    from aedmp.models.dmp_layer import LatentDMPLayer
    from aedmp.models.training import aedmp_from_checkpoint, autoencoder_from_checkpoint

    idx, space, x = evaluated_input(dataset, eval_trial, reference)
    if model == "noninteg":
        autoencoder = autoencoder_from_checkpoint(ae_checkpoint)
        layer = LatentDMPLayer(x.shape[1], dmp)
        out = non_integrated_reconstruction(autoencoder, layer, x)
    elif aedmp_checkpoint is None:
        raise ValueError(f"model {model!r} needs its AE-DMP checkpoint")
    elif reference is not None:
        trained = aedmp_from_checkpoint(aedmp_checkpoint)
        out = non_integrated_reconstruction(trained.autoencoder, trained.dmp, x)
    else:
        out = aedmp_from_checkpoint(aedmp_checkpoint).reconstruct(x, torch.as_tensor(idx))
    return learned_evaluation(dataset, idx, space, out)


def learned_evaluation(dataset: Dataset, idx: np.ndarray, space: Dataset, out: dict) -> tuple:
    """:func:`evaluation` of a learned model's output ``out`` (reconstruction in ``space``'s
    normalisation, latent and latent rollout tensors)."""
    latents = {k: out[k].numpy() for k in ("latent", "latent_rollout")}
    return evaluation(dataset, idx, space.to_radians(out["reconstruction"].numpy()), **latents)


def aggregate_seeds(per_seed: Sequence[dict]) -> dict:
    """Combine per-seed metrics: mse/sd are means over seeds, ``seed_spread`` is the
    standard deviation of the per-seed MSEs (how much a model's number moves with the seed)."""
    if not per_seed:
        raise ValueError("no per-seed metrics to aggregate")
    mses = [m["mse"] for m in per_seed]
    mse, spread = mean_sd(mses)
    channels = list(per_seed[0]["per_joint_mse"])
    out = dict(per_seed[0])
    out.update(
        {
            "mse": mse,
            "sd": float(np.mean([m["sd"] for m in per_seed])),
            "seed_spread": spread,
            "per_seed_mse": mses,
            "seeds": [m["seed"] for m in per_seed],
            "per_joint_mse": {
                c: float(np.mean([m["per_joint_mse"][c] for m in per_seed])) for c in channels
            },
            "per_joint_r2": {
                c: float(np.mean([m["per_joint_r2"][c] for m in per_seed])) for c in channels
            },
        }
    )
    out.pop("seed", None)
    return out


TABLE1_COLUMNS = "movement subject trials model mse sd seeds seed_spread paper_mse paper_sd".split()


NOT_CONFIGURED = "not run: not in this configuration"


def table1_columns(movements: Sequence[str]) -> list[str]:
    """Table I's columns: the configured ``movements`` and, in the paper's column order,
    every movement of the paper's Table I that the configuration leaves out (its cells
    then say so, instead of the column silently vanishing). Movements the paper does not
    have keep their configured place after the paper's."""
    order = list(paper.TABLE1)
    configured = list(movements)
    columns = configured + [m for m in order if m not in configured]
    return sorted(
        columns,
        key=lambda m: order.index(m) if m in order else len(order) + configured.index(m),
    )


def table1_rows(
    metrics: Mapping[tuple[str, str], dict],
    movements: Sequence[str],
    models: Sequence[str],
    availability: Mapping[str, dict],
) -> list[dict]:
    """One row per (movement, model); a movement the data source lacks gets rows with
    empty values and its skipped trials named, one that is not a dataset of the
    configuration (``availability`` has no entry) rows saying so."""
    rows = []
    for movement in movements:
        avail = availability.get(movement, {})
        not_run = (
            NOT_CONFIGURED
            if movement not in availability
            else "not run: missing " + " ".join(avail.get("trials_skipped", []))
        )
        for model in models:
            p_mse, p_sd = paper.TABLE1.get(movement, {}).get(model, (math.nan, math.nan))
            m = metrics.get((movement, model))
            row = {
                "movement": movement,
                "subject": paper.TABLE1_SUBJECT.get(movement, ""),
                "trials": avail.get("eval_trial", "") if m else not_run,
                "model": model,
                "mse": m["mse"] if m else math.nan,
                "sd": m["sd"] if m else math.nan,
                "seeds": " ".join(str(s) for s in m.get("seeds", [])) if m else "",
                "seed_spread": m.get("seed_spread", 0.0) if m else math.nan,
                "paper_mse": p_mse,
                "paper_sd": p_sd,
            }
            rows.append(row)
    return rows


def rows_to_csv(rows: Sequence[dict]) -> str:
    return csv_table(rows, TABLE1_COLUMNS, number_cell)


def _cell(row: dict) -> str:
    """``MSE ± SD`` as the paper, and the spread of the MSE over seeds where there are several."""
    if math.isnan(row["mse"]):
        return "not run"
    spread = f" (seeds: ±{row['seed_spread']:.1e})" if row.get("seed_spread") else ""
    return f"{row['mse']:.2e} ± {row['sd']:.1e}{spread}"


def _by_model(rows: Sequence[dict], ours: Callable, theirs: Callable, label: Callable) -> list:
    """Movements as columns (as the paper): per model a row of ours above the paper's."""
    movements = list(dict.fromkeys(r["movement"] for r in rows))
    by = {(r["movement"], r["model"]): r for r in rows}
    body = []
    for model in dict.fromkeys(r["model"] for r in rows):
        name = label(paper.MODEL_LABELS.get(model, model))
        body.append([f"{name} (ours)", *(ours(by[(m, model)]) for m in movements)])
        body.append([f"{name} (paper)", *(theirs(by[(m, model)]) for m in movements)])
    return movements, body


def rows_to_markdown(rows: Sequence[dict]) -> str:
    """Markdown table: movements as columns (as the paper), ours above the paper's value."""
    movements, body = _by_model(
        rows, _cell, lambda r: f"{r['paper_mse']:.2e} ± {r['paper_sd']:.1e}", str
    )
    head = [
        f"{paper.MOVEMENT_LABELS.get(m, m)} {paper.TABLE1_SUBJECT.get(m, '')}" for m in movements
    ]
    return markdown_table(["model", *head], body)


def _sci(x: float) -> str:
    if math.isnan(x):
        return "--"
    exp = int(math.floor(math.log10(abs(x)))) if x else 0
    return f"${x / 10**exp:.2g}\\cdot 10^{{{exp}}}$"


def rows_to_latex(rows: Sequence[dict]) -> str:
    movements, body = _by_model(
        rows,
        lambda r: "not run" if math.isnan(r["mse"]) else f"{_sci(r['mse'])} $\\pm$ {_sci(r['sd'])}",
        lambda r: f"{_sci(r['paper_mse'])} $\\pm$ {_sci(r['paper_sd'])}",
        lambda name: name.replace("λ", "$\\lambda$"),
    )
    head = ["movement", *(paper.MOVEMENT_LABELS.get(m, m) for m in movements)]
    return latex_table(head, body, "l" + "c" * len(movements))

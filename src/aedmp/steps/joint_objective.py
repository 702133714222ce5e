"""Workflow steps of the eq. 9 readings study (rules in joint_objective.smk): the other
reading's AE-DMPs, trained in one job, and the table comparing both readings."""

from __future__ import annotations

from types import SimpleNamespace

from aedmp.atomic import write_json_atomic
from aedmp.data.preprocess import load_dataset
from aedmp.settings import DMPSettings, FinetuneSettings
from aedmp.steps import load_json, log, params_of
from aedmp.steps.generalisation import (
    _fold_checkpoints,
    _folds,
    fold_checkpoints_of,
    load_bundle,
)

BUNDLE_KIND = "joint_objective_bundle"


def _per_movement(paths, movements, per: int) -> dict[str, list]:
    """A movement-major flat input list cut into ``per`` entries per movement."""
    paths = list(paths)
    if len(paths) != per * len(movements):
        raise ValueError(f"{len(paths)} inputs for {len(movements)} movements × {per}")
    return {m: paths[k * per : (k + 1) * per] for k, m in enumerate(movements)}


def train_joint_objective(job: SimpleNamespace) -> None:
    """The AE-DMPs of the reading of eq. 9 that ``training.finetune_masking`` does not
    train: Table I's (AE-DMP and its λ = 0 ablation, every seed, from Table I's
    autoencoders) and the generalisation folds' (AE-DMP, the fold seeds, from the fold
    autoencoders), each group of one shape as one batched computation."""

    from aedmp.experiments.joint_objective import other_reading, reading_of, train_in_sample
    from aedmp.models.model_file import load_model_file, save_torch_atomic
    from aedmp.models.training import train_aedmp_variants

    p = params_of(job)
    training = other_reading(FinetuneSettings.from_mapping(p["training"]))
    dmp = DMPSettings.from_mapping(p["dmp"])
    movements, seeds, fold_seeds = p["movements"], p["seeds"], p["fold_seeds"]
    train_sets = {
        m: load_dataset(path).sequences
        for m, path in zip(movements, job.input.train_sets, strict=True)
    }
    ae_paths = _per_movement(job.input.autoencoders, movements, len(seeds))
    in_sample = train_in_sample(
        train_sets,
        {m: [load_model_file(path) for path in ae_paths[m]] for m in movements},
        dmp,
        training,
        penalties={v: tuple(pair) for v, pair in p["penalties"].items()},
        seeds=seeds,
    )
    folds_out = {}
    for movement in p["fold_movements"]:
        # held-out trial -> fold, trial -> seed -> fold autoencoder checkpoint (inputs
        # folds_{movement} and ae_{movement}_bundle or ae_{movement}_models)
        folds = _folds(getattr(job.input, f"folds_{movement}"))
        ae = _fold_checkpoints(job, f"ae_{movement}", folds, fold_seeds)
        runs = train_aedmp_variants(
            [f.sequences for f in folds.values()],
            [[ae[t][s] for s in fold_seeds] for t in folds],
            dmp,
            training,
            penalties={"aedmp": tuple(p["fold_penalty"])},
            seeds=fold_seeds,
        )["aedmp"]
        folds_out[movement] = fold_checkpoints_of(folds, runs)
    bundle = {
        "kind": BUNDLE_KIND,
        "reading": reading_of(training.masking),
        "seeds": list(seeds),
        "fold_seeds": list(fold_seeds),
        "in_sample": in_sample,
        "folds": folds_out,
    }
    save_torch_atomic(job.output.models, bundle)
    log.info("trained the %s reading of eq. 9", bundle["reading"])


def joint_objective(job: SimpleNamespace) -> None:
    """``joint_objective.csv`` and its metrics: both readings of eq. 9, in sample (Table
    I's evaluation) and held out (the generalisation folds)."""
    from aedmp.atomic import write_text_atomic
    from aedmp.experiments import paper
    from aedmp.experiments.generalisation import FitSettings, _fold_tests, represent_heldout
    from aedmp.experiments.joint_objective import READINGS, rows_to_csv, study
    from aedmp.experiments.protocols import evaluate_reading
    from aedmp.models.model_file import load_model_file
    from aedmp.models.training import aedmp_from_checkpoint

    p = params_of(job)
    dmp = DMPSettings.from_mapping(p["dmp"])
    bundle = load_bundle(job.input.models, BUNDLE_KIND, "eq. 9 study bundle")
    default, other = p["default_reading"], bundle["reading"]
    if {default, other} != set(READINGS):
        raise ValueError(f"the bundle holds the {other} reading, the default is {default}")
    movements, seeds = p["movements"], p["seeds"]
    in_sample: dict = {default: {}, other: {}}
    ae_paths = _per_movement(job.input.autoencoders, movements, len(seeds))
    models = ("aedmp", "aedmp_nolambda")
    for k, movement in enumerate(movements):
        table1 = load_json(job.input.protocol_results[k])
        in_sample[default][movement] = {m: table1["models"][m]["per_seed_mse"] for m in models}
        checkpoints = {m: dict(zip(seeds, bundle["in_sample"][movement][m])) for m in models}
        checkpoints["ae"] = {s: load_model_file(path) for s, path in zip(seeds, ae_paths[movement])}
        result = evaluate_reading(
            p["reading"],
            load_dataset(job.input.data[k]),
            p["eval_trials"][movement],
            load_dataset(job.input.train_sets[k]),
            checkpoints,
            dmp,
            n_components=p["n_components"],
        )
        in_sample[other][movement] = {m: result["models"][m]["per_seed_mse"] for m in models}
    heldout: dict = {default: {}, other: {}}
    fit = FitSettings.from_mapping(p["fit"])
    for k, movement in enumerate(p["fold_movements"]):
        generalisation = load_json(job.input.heldout[k])
        heldout[default][movement] = {
            trial: entry["aedmp"]["per_seed"] for trial, entry in generalisation["per_fold"].items()
        }
        folds = _folds(getattr(job.input, f"folds_{movement}"))
        tests, layer, _ = _fold_tests(load_dataset(job.input.full[k]), folds, dmp)
        models = {
            trial: [aedmp_from_checkpoint(c) for c in bundle["folds"][movement][trial]]
            for trial in folds
        }
        represented = represent_heldout("aedmp", tests, folds, models, layer, fit)
        heldout[other][movement] = {t: r["per_seed"] for t, r in represented.items()}
    result = study(
        in_sample,
        heldout,
        {m: paper.TABLE1.get(m, {}).get("aedmp", (None,))[0] for m in movements},
        default=default,
    )
    for c in result["comparisons"]:
        shown = {k: v for k, v in c.items() if k in ("in_sample", "heldout")}
        log.info("%s %s: %s", c["movement"], c["model"], shown)
    write_text_atomic(job.output.csv, rows_to_csv(result["rows"]))
    result.update(
        {
            "seeds": seeds,
            "fold_seeds": bundle["fold_seeds"],
            "table1_protocol": p["reading"],
            "unit": "rad^2 (MSE over every frame and joint)",
            "in_sample_per_seed": in_sample,
            "heldout_per_fold": {
                r: {m: {t: list(map(float, v)) for t, v in f.items()} for m, f in held.items()}
                for r, held in heldout.items()
            },
            "settings": p,
        }
    )
    write_json_atomic(job.output.summary, result)

"""Eq. 9 under both readings (issue 25, item 4): the masked reading really trains other
models, reproducibly from the seed; the study's comparison, sign test and report section
say which reading scores better, and a swapped reading changes the verdict."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from aedmp.experiments.joint_objective import (
    CSV_COLUMNS,
    other_reading,
    reading_of,
    rows_to_csv,
    sign_test,
    study,
    train_in_sample,
)
from aedmp.models.training import train_aedmp_variants, train_autoencoder_runs
from aedmp.report import section
from aedmp.settings import AutoencoderSettings, DMPSettings, FinetuneSettings, PretrainSettings


def test_sign_test_is_the_exact_binomial():
    assert sign_test([1.0] * 10) == {"n": 10, "positive": 10, "negative": 0, "p": 2 / 1024}
    # 8 of 10 one way: P(X <= 2) = (1 + 10 + 45) / 1024, two-sided.
    assert sign_test([-1.0] * 8 + [1.0] * 2)["p"] == pytest.approx(2 * 56 / 1024)
    assert sign_test([0.0, 0.0]) == {"n": 0, "positive": 0, "negative": 0, "p": 1.0}
    assert sign_test([1.0, -1.0])["p"] == 1.0


def _study(masked_lower: bool):
    low, high = [1e-4, 2e-4], [3e-4, 4e-4]
    masked, unmasked = (low, high) if masked_lower else (high, low)
    in_sample = {
        "masked": {"walking": {"aedmp": masked, "aedmp_nolambda": high}},
        "unmasked": {"walking": {"aedmp": unmasked, "aedmp_nolambda": low}},
    }
    folds = [f"35_{k:02d}" for k in range(1, 7)]
    # masked lower in 5 of 6 folds (or higher, swapped)
    m = {f: [1.0 if k else 3.0] for k, f in enumerate(folds)}
    u = {f: [2.0] for f in folds}
    heldout = {
        "masked": {"walking": m if masked_lower else u},
        "unmasked": {"walking": u if masked_lower else m},
    }
    return study(in_sample, heldout, {"walking": 3.3e-4}, default="masked")


def test_study_says_which_reading_scores_better_and_swapping_flips_it():
    result = _study(masked_lower=True)
    aedmp, ablation = result["comparisons"]
    assert aedmp["in_sample"] == {
        "masked": pytest.approx(1.5e-4),
        "unmasked": pytest.approx(3.5e-4),
        "better": "masked",
        "n_seeds": 2,
    }
    assert ablation["in_sample"]["better"] == "unmasked"
    held = aedmp["heldout"]
    assert (held["masked_lower_in_folds"], held["unmasked_lower_in_folds"]) == (5, 1)
    assert held["n_folds"] == 6 and held["sign_test_p"] == pytest.approx(2 * 7 / 64)
    assert held["masked"] == pytest.approx((5 * 1.0 + 3.0) / 6)
    assert held["better"] == "masked"
    assert "heldout" not in ablation  # the fold models are AE-DMP only
    swapped = _study(masked_lower=False)["comparisons"][0]
    assert swapped["in_sample"]["better"] == "unmasked"
    assert swapped["heldout"]["better"] == "unmasked"
    assert swapped["heldout"]["masked_lower_in_folds"] == 1


def test_rows_and_csv_carry_both_readings_and_the_paper():
    result = _study(masked_lower=True)
    rows = {(r["reading"], r["model"]): r for r in result["rows"]}
    assert set(rows) == {
        (r, m) for r in ("masked", "unmasked") for m in ("aedmp", "aedmp_nolambda")
    }
    assert rows["masked", "aedmp"]["paper_in_sample_mse"] == 3.3e-4
    assert rows["masked", "aedmp_nolambda"]["paper_in_sample_mse"] is None
    assert rows["unmasked", "aedmp"]["heldout_mse"] == 2.0
    assert rows["masked", "aedmp"]["in_sample_seed_sd"] == pytest.approx(
        np.std([1e-4, 2e-4], ddof=1)
    )
    lines = rows_to_csv(result["rows"]).splitlines()
    assert lines[0] == ",".join(CSV_COLUMNS) and len(lines) == 5
    assert lines[1].startswith("masked,walking,aedmp,0.00015,")


def test_mismatched_folds_and_unknown_default_are_refused():
    result = _study(masked_lower=True)
    assert result["default"] == "masked"
    with pytest.raises(ValueError, match="unknown reading"):
        study({}, {}, {}, default="noisy")
    with pytest.raises(ValueError, match="held-out folds differ"):
        study(
            {r: {"walking": {"aedmp": [1.0]}} for r in ("masked", "unmasked")},
            {"masked": {"walking": {"a": [1.0]}}, "unmasked": {"walking": {"b": [1.0]}}},
            {},
            default="masked",
        )


def test_report_section_states_the_verdicts_and_n():
    result = {**_study(masked_lower=True), "seeds": [0, 1], "fold_seeds": [0]}
    result["table1_protocol"] = "one_sequence"
    text = "\n".join(section("joint_objective", result))
    assert "trained `masked`" in text
    assert (
        "| walking | AE-DMP | 1.50e-04 | 3.50e-04 | masked | 1.33e+00 | 2.00e+00 | 5 of 6 | 0.22 |"
        in text
    )
    assert "better `masked` in 1 of 1 movements" in text
    assert "masked is lower in 5 of 6 folds" in text and "n = 6 folds × 1 seed(s)" in text


def test_reading_names_and_the_other_reading():
    assert reading_of(True) == "masked" and reading_of(False) == "unmasked"
    assert other_reading(FinetuneSettings(masking=True)).masking is False
    assert other_reading(FinetuneSettings(masking=False)) == FinetuneSettings(masking=True)


@pytest.fixture(scope="module")
def tiny(walking_dataset):
    x = walking_dataset.sequences[:2]
    ae = AutoencoderSettings(hidden=(12, 3))
    checkpoints = [
        c
        for c, _ in train_autoencoder_runs(
            x, ae, PretrainSettings(epochs=3, device="cpu"), seeds=[0, 1]
        )
    ]
    return x, checkpoints


def _train(x, checkpoints, masking: bool, seeds=(0, 1)):
    training = FinetuneSettings(
        epochs=4, lr=1e-2, device="cpu", precision="float64", masking=masking
    )
    runs = train_aedmp_variants(
        [x],
        [list(checkpoints)],
        DMPSettings(),
        training,
        penalties={"aedmp": (1e-8, 0.0)},
        seeds=list(seeds),
    )
    return [c for c, _ in runs["aedmp"][0]]


def test_masked_joint_training_is_other_models_reproducible_by_seed(tiny):
    x, checkpoints = tiny
    masked, again, plain = (
        _train(x, checkpoints, True),
        _train(x, checkpoints, True),
        _train(x, checkpoints, False),
    )
    assert [c["joint_masking"] for c in masked] == [True, True]
    assert [c["joint_masking"] for c in plain] == [False, False]
    for a, b, c in zip(masked, again, plain):
        for name, value in a["state_dict"].items():
            assert torch.equal(value, b["state_dict"][name]), name
        w = "autoencoder.weights.0"
        assert not torch.allclose(a["state_dict"][w], c["state_dict"][w], atol=1e-9)
    # Seed 1's masks are its own: trained alone it gives the model it gives beside seed 0.
    alone = _train(x, checkpoints[1:], True, seeds=(1,))[0]
    for name, value in alone["state_dict"].items():
        assert torch.allclose(value, masked[1]["state_dict"][name], atol=1e-10), name


def test_train_in_sample_batches_movements_of_one_shape(tiny):
    x, checkpoints = tiny
    training = FinetuneSettings(epochs=2, device="cpu", precision="float64", masking=True)
    out = train_in_sample(
        {"a": x, "b": x + 0.01, "c": x[:1]},
        {"a": checkpoints, "b": checkpoints, "c": checkpoints},
        DMPSettings(),
        training,
        penalties={"aedmp": (1e-8, 0.0), "aedmp_nolambda": (0.0, 0.0)},
        seeds=[0, 1],
    )
    assert set(out) == {"a", "b", "c"}
    assert all(len(out[m][v]) == 2 for m in out for v in ("aedmp", "aedmp_nolambda"))
    assert out["c"]["aedmp"][0]["n_demos"] == 1 and out["a"]["aedmp"][0]["n_demos"] == 2
    assert out["a"]["aedmp_nolambda"][0]["lambda_forcing"] == 0.0
    assert math.isfinite(float(out["b"]["aedmp"][1]["state_dict"]["forcing_weights"].abs().sum()))

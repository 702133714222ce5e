"""The one rule of every held-out verdict (fold_verdict: sign test over folds of the
seed-mean error, bootstrap interval of the geometric-mean ratio), the III-E recipe chosen
on training trials only, and the joint-space baselines that must generalise."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import torch

from aedmp.experiments import generalisation as gen
from aedmp.experiments import verdict_statistics as stats
from aedmp.models.aedmp import AEDMP
from aedmp.models.autoencoder import TiedDenoisingAutoencoder
from aedmp.models.dmp_layer import LatentDMPLayer
from aedmp.settings import DMPSettings

SETTINGS = stats.VerdictSettings(bootstrap_samples=2000)


def _folds(n: int, ratio: float, seed: int = 0) -> tuple[dict, dict]:
    """n folds where ``ours`` = ratio × ``theirs`` with a little per-fold noise."""
    rng = np.random.default_rng(seed)
    theirs = {f"t{k:02d}": float(v) for k, v in enumerate(rng.uniform(1e-3, 5e-3, n))}
    ours = {f: v * ratio * float(rng.uniform(0.9, 1.1)) for f, v in theirs.items()}
    return ours, theirs


@pytest.mark.parametrize(
    ("k", "n", "p"),
    [
        (13, 13, 2 / 2**13),
        (0, 13, 2 / 2**13),
        (4, 4, 0.125),
        (8, 10, 2 * (1 + 10 + 45) / 1024),
        (2, 10, 2 * (1 + 10 + 45) / 1024),
        (5, 10, 1.0),
        (0, 0, 1.0),
    ],
)
def test_sign_test_p_is_the_exact_two_sided_binomial_tail(k, n, p):
    assert stats.sign_test_p(k, n) == pytest.approx(p, rel=1e-12)


def test_sign_test_refuses_a_count_above_n():
    with pytest.raises(ValueError, match="0 <= n_lower <= n"):
        stats.sign_test_p(5, 4)


def test_a_lower_error_in_every_fold_holds_and_swapped_it_fails():
    ours, theirs = _folds(13, 0.5)
    v = stats.fold_verdict(ours, theirs, SETTINGS)
    assert v["verdict"] == "holds"
    assert (v["folds_lower"], v["n_folds"]) == (13, 13)
    assert v["p_sign"] == pytest.approx(2 / 2**13)
    assert 0.45 < v["ratio_geomean"] < 0.55
    assert v["ratio_ci95"][0] <= v["ratio_geomean"] <= v["ratio_ci95"][1] < 1.0
    swapped = stats.fold_verdict(theirs, ours, SETTINGS)  # the arguments swapped: the opposite
    assert swapped["verdict"] == "fails" and swapped["folds_lower"] == 0
    assert swapped["ratio_geomean"] == pytest.approx(1 / v["ratio_geomean"])
    assert swapped["ratio_ci95"][0] > 1.0


def test_one_fold_or_four_folds_never_give_a_verdict():
    ours, theirs = _folds(13, 0.1)
    one = {f: ours[f] for f in list(ours)[:1]}
    v = stats.fold_verdict(one, theirs, SETTINGS)
    assert v["n_folds"] == 1 and v["verdict"] == "inconclusive" and v["p_sign"] == 1.0
    four = {f: ours[f] for f in list(ours)[:4]}  # kicking: the smallest p of 4 folds is 0.125
    v = stats.fold_verdict(four, theirs, SETTINGS)
    assert v["folds_lower"] == 4 and v["verdict"] == "inconclusive"
    assert v["p_sign"] == pytest.approx(0.125)


def test_no_difference_is_inconclusive():
    ours, theirs = _folds(13, 1.0)
    alternate = {f: v * (0.8 if k % 2 else 1.25) for k, (f, v) in enumerate(theirs.items())}
    v = stats.fold_verdict(alternate, theirs, SETTINGS)
    assert v["verdict"] == "inconclusive" and v["folds_lower"] == 6


def test_the_fold_value_is_the_mean_over_its_seeds_not_the_first_seed():
    # seed 0 alone is lower in every fold; the seed means are higher in every fold
    theirs = {f"t{k}": [1.0] for k in range(12)}
    ours = {f: [0.5, 2.0, 2.0] for f in theirs}
    v = stats.fold_verdict(ours, theirs, SETTINGS)
    assert v["verdict"] == "fails" and v["folds_higher"] == 12
    assert v["ours"] == pytest.approx(1.5)
    assert v["n_seeds"] == {"ours": 3, "theirs": 1}
    first_seed = stats.fold_verdict({f: s[0] for f, s in ours.items()}, theirs, SETTINGS)
    assert first_seed["verdict"] == "holds"  # what a one-seed rule would have said


def test_the_bootstrap_is_seeded_and_recorded():
    ours, theirs = _folds(13, 0.7, seed=3)
    a = stats.fold_verdict(ours, theirs, stats.VerdictSettings(bootstrap_seed=5))
    b = stats.fold_verdict(ours, theirs, stats.VerdictSettings(bootstrap_seed=5))
    c = stats.fold_verdict(ours, theirs, stats.VerdictSettings(bootstrap_seed=6))
    assert a["ratio_ci95"] == b["ratio_ci95"] and a["bootstrap_seed"] == 5
    assert c["ratio_ci95"] != a["ratio_ci95"]
    constant = stats.fold_verdict({f: 0.5 * v for f, v in theirs.items()}, theirs, SETTINGS)
    assert constant["ratio_ci95"] == pytest.approx([0.5, 0.5])


def test_only_common_folds_are_compared():
    ours, theirs = _folds(13, 0.5)
    with pytest.raises(ValueError, match="no fold in common"):
        stats.fold_verdict({"x": 1.0}, theirs, SETTINGS)
    v = stats.fold_verdict({**ours, "extra": 0.0}, theirs, SETTINGS)
    assert v["n_folds"] == 13


def test_verdict_settings_defaults_are_the_schemas():
    from pathlib import Path

    import yaml

    schema = yaml.safe_load(
        (Path(__file__).resolve().parents[1] / "workflow/schemas/config.schema.yaml").read_text()
    )["properties"]["generalisation"]["properties"]
    defaults = stats.VerdictSettings()
    for name in ("verdict_alpha", "bootstrap_samples", "bootstrap_seed"):
        assert getattr(defaults, name) == schema[name]["default"], name


def _summary_entry(per_fold_seeds: dict) -> dict:
    per_fold = {f: float(np.mean(v)) for f, v in per_fold_seeds.items()}
    return {
        "mse": float(np.mean(list(per_fold.values()))),
        "sd_over_folds": 0.0,
        "per_fold": per_fold,
        "per_fold_seeds": per_fold_seeds,
    }


def test_every_held_out_verdict_uses_the_fold_rule_over_seeds():
    folds = [f"t{k}" for k in range(13)]
    low = {f: [1.0, 1.1, 0.9] for f in folds}
    high = {f: [2.0] for f in folds}
    summary = {
        "heldout": {"walking": {"aedmp": _summary_entry(low), "dmp": _summary_entry(high)}},
        "missing": {
            "walking": {
                "aedmp_cv": _summary_entry(low),
                "aedmp_map": _summary_entry(low),
                "nearest_copy": _summary_entry(high),
                "hold_last_pose": _summary_entry(high),
            }
        },
    }
    v = gen.verdicts(summary, SETTINGS)
    for verdict in (
        v["heldout"]["walking"]["dmp"],
        v["iiie_heldout"]["walking"]["nearest_copy"],
        v["iiie_heldout"]["walking"]["hold_last_pose"],
        v["missing"]["walking"]["vs"]["nearest_copy"],
    ):
        assert verdict["verdict"] == "holds" and verdict["n_folds"] == 13
        assert verdict["n_seeds"] == {"ours": 3, "theirs": 1}
        assert verdict["p_sign"] == pytest.approx(2 / 2**13)
    assert set(v["iiie_heldout"]["walking"]) == {"nearest_copy", "hold_last_pose"}


def test_the_report_states_n_test_and_interval_of_a_held_out_verdict():
    from aedmp.report import section

    folds = [f"t{k}" for k in range(13)]
    cv = {f: [1e-3, 1e-3, 1e-3] for f in folds}
    copy = {f: [2e-3] for f in folds}
    methods = {"aedmp_cv": _summary_entry(cv), "nearest_copy": _summary_entry(copy)}
    gen_summary = {
        "missing": {"walking": methods},
        "missing_recipes": {"walking": dict.fromkeys(folds, "nearest_shifted")},
        "fold_seeds": [0, 1, 2],
    }
    gen_summary["verdicts"] = gen.verdicts(gen_summary, SETTINGS)
    text = "\n".join(section("iiie_heldout", gen_summary))
    assert "13 leave-one-trial-out folds × 3 fold-model seeds" in text
    assert "nearest shifted in 13" in text
    assert (
        "| nearest training copy (baseline) | 2.00e-03 | 2.00e-03 [2.00e-03, 2.00e-03] |  | "
        "**holds** (lower in 13/13 folds × 3 vs 1 seeds, sign test p = 0.00024; ratio 0.50 "
        "[0.50, 0.50]) |" in text
    )
    assert "| AE-DMP, recipe chosen on the fold's training trials | 1.00e-03 |" in text
    assert "| reproduced | (ours) |" in text  # 1e-3 / the paper's 8.1e-4 = 1.23


def test_one_trial_gives_no_iiie_held_out_verdict():
    from aedmp.report import section

    ms = {
        "reading": "held_out",
        "test_data_note": "35_13",
        "method": "nearest_shifted",
        "aedmp": {"mse": 1e-2, "sd": 3e-2},
        "seeds": [0],
        "baselines": {"nearest_copy": {"mse": 5e-3, "sd": 1e-2}},
    }
    text = "\n".join(section("missing_section", ms))
    assert "| worse |" not in text and "one trial: see the verdict over every fold below" in text
    assert "no held-out verdict is given" in text


@pytest.fixture(scope="module")
def demos():
    torch.manual_seed(0)
    t = torch.linspace(0, 1, 30, dtype=torch.float64)[None, :, None]
    phase = torch.rand(5, 1, 6, dtype=torch.float64) * 3
    return (0.4 * torch.sin(2 * math.pi * t + phase) + 0.1 * torch.rand(5, 1, 6)).double()


def test_training_weight_dmps_generalise_from_the_training_demonstrations(demos):
    layer = LatentDMPLayer(30, DMPSettings(n_kernels=8))
    test = demos[:1].numpy()
    # the test trial among identical training copies: both baselines are its own LS fit
    out = gen.training_dmp_baselines(np.repeat(test, 3, axis=0), test, layer)
    with torch.no_grad():
        own = layer.rollout(
            layer.fit_weights(demos[:1]),
            demos[:1, 0],
            demos[:1, -1],
            layer.initial_velocity(demos[:1]),
        ).numpy()
    for rollout in out.values():
        np.testing.assert_allclose(rollout, own, atol=1e-10)
    # other trials only: the nearest start is demonstration k; its weights, the test's start/goal
    train = demos[1:].numpy()
    out = gen.training_dmp_baselines(train, test, layer)
    k = int(((demos[1:, 0] - demos[0, 0]) ** 2).sum(-1).argmin())
    with torch.no_grad():
        w = layer.fit_weights(demos[1:])
        v0 = layer.initial_velocity(demos[:1])
        nearest = layer.rollout(w[k : k + 1], demos[:1, 0], demos[:1, -1], v0).numpy()
        mean = layer.rollout(w.mean(0, keepdim=True), demos[:1, 0], demos[:1, -1], v0).numpy()
    np.testing.assert_allclose(out["dmp_nearest_weights"], nearest, atol=1e-10)
    np.testing.assert_allclose(out["dmp_mean_weights"], mean, atol=1e-10)
    assert np.abs(out["dmp_mean_weights"] - own).max() > 1e-3  # it did not see the trial
    np.testing.assert_allclose(out["dmp_mean_weights"][:, 0], test[:, 0], atol=1e-12)


def _aedmp(x: torch.Tensor) -> AEDMP:
    torch.manual_seed(1)
    layer = LatentDMPLayer(x.shape[1], DMPSettings(n_kernels=8))
    model = AEDMP(TiedDenoisingAutoencoder(x.shape[-1], (5, 3), 0.0).double(), x.shape[0], layer)
    model = model.double().eval()
    model.init_forcing_weights(x)
    return model


def test_recipe_cross_validation_never_uses_the_filled_demonstrations_own_weights(demos):
    model = _aedmp(demos)
    scale = np.ones(demos.shape[-1])
    before = gen.recipe_loo_errors(model, demos.numpy(), scale, 8)
    assert set(before) == {"nearest_shifted", "nearest_absolute", "mean"}
    with torch.no_grad():
        model.forcing_weights[0] += 1e3  # demonstration 0's own weights: garbage
    after = gen.recipe_loo_errors(model, demos.numpy(), scale, 8)
    for recipe in before:
        assert after[recipe][0] == pytest.approx(before[recipe][0], rel=1e-12), recipe
        assert after[recipe].shape == (demos.shape[0],)
    assert after["mean"][1] > 1.2 * before["mean"][1]  # the others' fills do use them
    with pytest.raises(ValueError, match="at least 2"):
        gen.recipe_loo_errors(model, demos[:1].numpy(), scale, 8)


def test_the_recipe_is_the_lowest_mean_over_seeds():
    cv = [
        {"nearest_shifted": 1.0, "nearest_absolute": 5.0, "mean": 3.0, "map": 2.0},
        {"nearest_shifted": 9.0, "nearest_absolute": 1.0, "mean": 3.0, "map": 2.5},
    ]
    assert gen.choose_recipe(cv) == "map"  # 2.25 < 3 < 3 < 5
    assert gen.choose_recipe(cv[:1]) == "nearest_shifted"
    assert gen.choose_recipe([{"mean": 1.0}, {"mean": 2.0, "map": 0.0}]) == "mean"


def test_the_verdict_statistics_and_the_glitch_tables_load_without_torch():
    """verdict_statistics (and glitch_repair, which tests its verdicts with it) import numpy
    only: a fresh interpreter that imports them has not loaded torch."""
    code = (
        "import sys\n"
        "import aedmp.experiments.glitch_repair, aedmp.experiments.verdict_statistics\n"
        "print('torch' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"

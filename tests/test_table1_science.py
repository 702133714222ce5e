"""Table I's numbers against independent computations on real walking data: the DMP row
is a per-channel least-squares DMP written from the equations here; PCA-DMP a numpy SVD
and that DMP; AE-DMP and the non-integrated model the checkpoint's weights run by hand;
aggregation over seeds numpy on per-seed dicts; rows as the paper's table typed by hand."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import torch

import science_support as ref
from aedmp.experiments import table1
from aedmp.models.model_file import load_model_file, save_model_file
from aedmp.models.training import aedmp_from_checkpoint, train_aedmp_run, train_autoencoder_run
from aedmp.settings import AutoencoderSettings, DMPSettings, FinetuneSettings, PretrainSettings

DMP = DMPSettings()  # the configuration's: 20 kernels, α_z = 25, eq. 4, ridge 1e-6
EVAL = "35_01"
P = 0.1


def by_hand_mse(truth: np.ndarray, pred: np.ndarray) -> tuple[float, float]:
    err = (np.asarray(truth) - np.asarray(pred)) ** 2
    return float(np.sum(err) / err.size), float(np.sqrt(np.mean((err - err.mean()) ** 2)))


def radians_of(dataset, x_norm: np.ndarray) -> np.ndarray:
    return np.asarray(x_norm) * dataset.scale + dataset.offset


@pytest.fixture(scope="module")
def walk(walking_dataset):
    return walking_dataset


@pytest.fixture(scope="module")
def checkpoints(walk):
    """An autoencoder and an AE-DMP, each trained one epoch on the real walking data (the
    numbers below do not depend on how well they are trained, only on their weights)."""
    torch.set_num_threads(1)
    ae, _ = train_autoencoder_run(
        walk.sequences,
        AutoencoderSettings(masking_p=P),
        PretrainSettings(epochs=1, device="cpu"),
        seed=0,
    )
    aedmp, _ = train_aedmp_run(
        walk.sequences,
        ae,
        DMP,
        FinetuneSettings(epochs=1, device="cpu"),
        lambda_forcing=1e-8,
        eta_sparse=0.0,
        seed=0,
    )
    return ae, aedmp


# ---------------------------------------------------------------------------- DMP row


def test_dmp_row_equals_a_least_squares_dmp_written_from_the_equations(walk):
    summary, arrays = table1.evaluate_joint_dmp(walk, EVAL, DMP)
    (i,) = walk.sequences_of(EVAL)
    expected = radians_of(walk, ref.dmp_reproduction(walk.sequences[i]))
    np.testing.assert_allclose(arrays["prediction_rad"][0], expected, rtol=0, atol=1e-5)
    np.testing.assert_array_equal(arrays["truth_rad"][0], walk.radians[i])
    mse, sd = by_hand_mse(walk.radians[i], expected)
    assert summary["mse"] == pytest.approx(mse, rel=1e-4)
    assert summary["sd"] == pytest.approx(sd, rel=1e-4)
    assert summary["n_frames"] == 70 and summary["n_joints"] == 50
    per_joint = ((walk.radians[i] - expected) ** 2).mean(axis=0)
    np.testing.assert_allclose(
        [summary["per_joint_mse"][c] for c in walk.channels], per_joint, rtol=1e-3, atol=1e-12
    )
    # R² per joint by hand
    t = walk.radians[i]
    r2 = 1 - ((t - expected) ** 2).sum(0) / ((t - t.mean(0)) ** 2).sum(0)
    np.testing.assert_allclose(
        [summary["per_joint_r2"][c] for c in walk.channels], r2, rtol=0, atol=1e-4
    )
    # the DMP reproduces a demonstration far better than the sequence's own spread
    assert 0 < summary["mse"] < 0.01 * np.var(t)


def test_dmp_row_depends_on_the_evaluated_trial_and_the_settings(walk):
    a, _ = table1.evaluate_joint_dmp(walk, EVAL, DMP)
    b, _ = table1.evaluate_joint_dmp(walk, "35_02", DMP)
    c, _ = table1.evaluate_joint_dmp(walk, EVAL, DMPSettings(n_kernels=5))
    assert a["mse"] != b["mse"]
    assert c["mse"] > 2 * a["mse"]  # 5 kernels cannot follow a stride as 20 can
    with pytest.raises(KeyError):
        table1.evaluate_joint_dmp(walk, "35_99", DMP)


def test_sequence_dt_is_unit_duration():
    assert table1.sequence_dt(70) == pytest.approx(1 / 69)
    assert table1.sequence_dt(2) == 1.0


# ---------------------------------------------------------------------------- PCA-DMP


def test_pca_dmp_equals_numpy_svd_and_the_reference_dmp(walk):
    k = 5
    summary, arrays = table1.evaluate_pca_dmp(walk, EVAL, DMP, n_components=k)
    frames = walk.sequences.reshape(-1, 50)
    mean = frames.mean(0)
    _, sv, vt = np.linalg.svd(frames - mean, full_matrices=False)
    basis = vt[:k]
    (i,) = walk.sequences_of(EVAL)
    scores = (walk.sequences[i] - mean) @ basis.T
    # the components' signs are arbitrary: compare the subspace, then the reconstruction
    np.testing.assert_allclose(np.abs(arrays["latent"][0]), np.abs(scores), atol=1e-8)
    expected = radians_of(walk, ref.dmp_reproduction(scores) @ basis + mean)
    np.testing.assert_allclose(arrays["prediction_rad"][0], expected, rtol=0, atol=1e-5)
    mse, _ = by_hand_mse(walk.radians[i], expected)
    assert summary["mse"] == pytest.approx(mse, rel=1e-4)
    np.testing.assert_allclose(
        summary["pca_explained_variance_ratio"], (sv**2 / (sv**2).sum())[:k], rtol=1e-8
    )


def test_pca_dmp_with_every_component_is_the_joint_dmp(walk):
    # The DMP fit and rollout is one linear map applied to every channel alike, so it
    # commutes with the (affine, orthogonal) PCA map: with all 50 components PCA-DMP is DMP.
    full, _ = table1.evaluate_pca_dmp(walk, EVAL, DMP, n_components=50)
    joint, _ = table1.evaluate_joint_dmp(walk, EVAL, DMP)
    assert full["mse"] == pytest.approx(joint["mse"], rel=1e-6)
    few, _ = table1.evaluate_pca_dmp(walk, EVAL, DMP, n_components=2)
    assert few["mse"] > 5 * joint["mse"]  # 2 components lose most of a stride


def test_pca_dmp_with_a_reference_runs_in_the_references_normalisation(walk):
    # The reference being the dataset itself changes nothing.
    a, _ = table1.evaluate_pca_dmp(walk, EVAL, DMP, n_components=5)
    b, _ = table1.evaluate_pca_dmp(walk, EVAL, DMP, n_components=5, reference=walk)
    assert a["mse"] == pytest.approx(b["mse"], rel=1e-12)


# ---------------------------------------------------------------------------- learned models


def test_aedmp_row_is_the_models_own_rollout_run_by_hand(walk, checkpoints):
    ae, aedmp = checkpoints
    summary, arrays = table1.evaluate_learned_model(walk, EVAL, "aedmp", ae, aedmp, DMP)
    (i,) = walk.sequences_of(EVAL)
    state = aedmp["state_dict"]
    y = ref.encode(state, walk.sequences[i], P, prefix="autoencoder.")
    np.testing.assert_allclose(arrays["latent"][0], y, atol=1e-10)
    w = state["forcing_weights"][i].double().numpy()  # this demonstration's own weights
    v0 = ref.derivatives(y, 1 / 69)[0][0]
    roll = ref.rollout(w, y[0], y[-1], v0, 70)
    np.testing.assert_allclose(arrays["latent_rollout"][0], roll, atol=1e-5)
    expected = radians_of(walk, ref.decode(state, roll, prefix="autoencoder."))
    np.testing.assert_allclose(arrays["prediction_rad"][0], expected, atol=1e-5)
    assert summary["mse"] == pytest.approx(by_hand_mse(walk.radians[i], expected)[0], rel=1e-4)
    # another demonstration's weights would give another number: the index is used
    other = ref.rollout(state["forcing_weights"][i + 1].double().numpy(), y[0], y[-1], v0, 70)
    assert not np.allclose(other, roll, atol=1e-3)


def test_noninteg_row_is_a_least_squares_dmp_in_the_autoencoders_latent_space(walk, checkpoints):
    ae, aedmp = checkpoints
    summary, arrays = table1.evaluate_learned_model(walk, EVAL, "noninteg", ae, None, DMP)
    (i,) = walk.sequences_of(EVAL)
    y = ref.encode(ae["state_dict"], walk.sequences[i], P)
    roll = ref.dmp_reproduction(y)
    np.testing.assert_allclose(arrays["latent_rollout"][0], roll, atol=1e-5)
    expected = radians_of(walk, ref.decode(ae["state_dict"], roll))
    assert summary["mse"] == pytest.approx(by_hand_mse(walk.radians[i], expected)[0], rel=1e-4)
    # with a reference (walking_model reading) AE-DMP is the same recipe through its own
    # jointly trained autoencoder, not its stored weights
    ref_summary, ref_arrays = table1.evaluate_learned_model(
        walk, EVAL, "aedmp", ae, aedmp, DMP, reference=walk
    )
    y2 = ref.encode(aedmp["state_dict"], walk.sequences[i], P, prefix="autoencoder.")
    np.testing.assert_allclose(ref_arrays["latent_rollout"][0], ref.dmp_reproduction(y2), atol=1e-5)
    with pytest.raises(ValueError, match="needs its AE-DMP checkpoint"):
        table1.evaluate_learned_model(walk, EVAL, "aedmp", ae, None, DMP)


def test_aedmp_checkpoint_round_trip(tmp_path, walk, checkpoints):
    _, aedmp = checkpoints
    save_model_file(tmp_path / "m.pt", aedmp)
    back = load_model_file(tmp_path / "m.pt")
    assert set(back) == set(aedmp) | {"format", "format_version"}
    for k, v in aedmp["state_dict"].items():
        assert torch.equal(back["state_dict"][k], v), k
    a, b = aedmp_from_checkpoint(aedmp), aedmp_from_checkpoint(back)
    assert not b.training and b.dmp.n_kernels == 20 and b.forcing_weights.shape == (13, 5, 20)
    x = torch.as_tensor(walk.sequences, dtype=torch.float64)
    ra, rb = a.reconstruct(x, torch.arange(13)), b.reconstruct(x, torch.arange(13))
    for key in ("reconstruction", "latent", "latent_rollout"):
        assert torch.equal(ra[key], rb[key]), key
    # and the model it rebuilds is the one the weights say (decoder of its rollout)
    y = ref.encode(aedmp["state_dict"], walk.sequences[0], P, prefix="autoencoder.")
    np.testing.assert_allclose(rb["latent"][0].numpy(), y, atol=1e-10)


# ---------------------------------------------------------------------------- seeds, rows


def per_seed_metrics(n: int) -> list[dict]:
    rng = np.random.default_rng(3)
    out = []
    for s in range(n):
        out.append(
            {
                "seed": 10 + s,
                "mse": float(rng.uniform(1e-4, 1e-3)),
                "sd": float(rng.uniform(1e-3, 1e-2)),
                "per_joint_mse": {c: float(rng.uniform()) for c in ("a.rx", "b.ry")},
                "per_joint_r2": {c: float(rng.uniform()) for c in ("a.rx", "b.ry")},
                "unit": "rad^2",
            }
        )
    return out


def test_aggregate_seeds_against_numpy():
    per = per_seed_metrics(3)
    out = table1.aggregate_seeds(per)
    mses = np.array([m["mse"] for m in per])
    assert out["mse"] == pytest.approx(mses.mean(), rel=1e-12)
    assert out["sd"] == pytest.approx(np.mean([m["sd"] for m in per]), rel=1e-12)
    # sample SD (n − 1) by hand
    assert out["seed_spread"] == pytest.approx(
        math.sqrt(((mses - mses.mean()) ** 2).sum() / 2), rel=1e-12
    )
    assert out["per_seed_mse"] == mses.tolist() and out["seeds"] == [10, 11, 12]
    for c in ("a.rx", "b.ry"):
        assert out["per_joint_mse"][c] == pytest.approx(
            np.mean([m["per_joint_mse"][c] for m in per])
        )
        assert out["per_joint_r2"][c] == pytest.approx(np.mean([m["per_joint_r2"][c] for m in per]))
    assert "seed" not in out and out["unit"] == "rad^2"
    assert per[0]["seed"] == 10  # the inputs are left alone
    one = table1.aggregate_seeds(per[:1])
    assert one["seed_spread"] == 0.0 and one["mse"] == per[0]["mse"] and one["seeds"] == [10]
    two = table1.aggregate_seeds(per[:2])
    assert two["seed_spread"] == pytest.approx(abs(per[0]["mse"] - per[1]["mse"]) / math.sqrt(2))
    with pytest.raises(ValueError, match="no per-seed metrics"):
        table1.aggregate_seeds([])


def test_table1_rows_carry_the_papers_numbers_and_name_missing_trials():
    metrics = {
        ("walking", "dmp"): {"mse": 5e-4, "sd": 2e-3, "seeds": [], "seed_spread": 0.0},
        ("walking", "aedmp"): {"mse": 3e-4, "sd": 1e-3, "seeds": [0, 1], "seed_spread": 1e-5},
    }
    availability = {
        "walking": {"eval_trial": "35_01"},
        "taichi": {"trials_skipped": ["12_04"]},
    }
    rows = table1.table1_rows(metrics, ["walking", "taichi"], ["aedmp", "dmp"], availability)
    assert [(r["movement"], r["model"]) for r in rows] == [
        ("walking", "aedmp"),
        ("walking", "dmp"),
        ("taichi", "aedmp"),
        ("taichi", "dmp"),
    ]
    walk_aedmp, walk_dmp, tai, _ = rows
    # the paper's Table I, typed from the paper: walking AE-DMP 3.3e-4 ± 1.2e-3, DMP 5.6e-4 ± 2.5e-3
    assert (walk_aedmp["paper_mse"], walk_aedmp["paper_sd"]) == (3.3e-4, 1.2e-3)
    assert (walk_dmp["paper_mse"], walk_dmp["paper_sd"]) == (5.6e-4, 2.5e-3)
    assert (tai["paper_mse"], tai["paper_sd"]) == (3.4e-4, 1.7e-3)  # tai chi 120
    assert walk_aedmp["subject"] == "35" and tai["subject"] == "120"
    assert walk_aedmp["mse"] == 3e-4 and walk_aedmp["sd"] == 1e-3
    assert walk_aedmp["seeds"] == "0 1" and walk_aedmp["seed_spread"] == 1e-5
    assert walk_aedmp["trials"] == "35_01" and walk_dmp["seeds"] == ""
    assert tai["trials"] == "not run: missing 12_04"
    assert math.isnan(tai["mse"]) and math.isnan(tai["sd"]) and math.isnan(tai["seed_spread"])
    assert tai["seeds"] == ""
    csv = table1.rows_to_csv(rows).splitlines()
    assert csv[0] == ",".join(table1.TABLE1_COLUMNS)
    assert csv[1] == "walking,35,35_01,aedmp,0.0003,0.001,0 1,1e-05,0.00033,0.0012"
    assert csv[3] == "taichi,120,not run: missing 12_04,aedmp,,,,,0.00034,0.0017"
    md = re.sub(" +", " ", table1.rows_to_markdown(rows))  # pandas pads the columns
    assert "| AE-DMP (ours) | 3.00e-04 ± 1.0e-03 (seeds: ±1.0e-05) | not run |" in md
    assert "| DMP (paper) | 5.60e-04 ± 2.5e-03 | 2.60e-03 ± 1.3e-02 |" in md
    tex = table1.rows_to_latex(rows)
    assert "DMP (ours) & $5\\cdot 10^{-4}$ $\\pm$ $2\\cdot 10^{-3}$ & not run \\\\" in tex


def test_table1_keeps_the_papers_columns_a_configuration_leaves_out():
    # The default configuration has no tai chi (its only trial has no known hash).
    columns = table1.table1_columns(["walking", "balance", "kicking", "punching"])
    assert columns == ["walking", "balance", "kicking", "taichi", "punching"]
    # configured order is kept for the paper's movements; others follow them
    assert table1.table1_columns(
        ["jogging", "punching", "walking", "balance", "kicking", "taichi"]
    ) == ["walking", "balance", "kicking", "taichi", "punching", "jogging"]
    availability = {"walking": {"eval_trial": "35_01", "trials_skipped": []}}
    rows = table1.table1_rows({}, ["walking", "taichi"], ["dmp"], availability)
    assert [r["trials"] for r in rows] == ["not run: missing ", table1.NOT_CONFIGURED]
    assert table1.NOT_CONFIGURED == "not run: not in this configuration"
    assert rows[1]["paper_mse"] == 2.6e-3 and math.isnan(rows[1]["mse"])

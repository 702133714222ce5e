"""Missing-joint imputation with the denoising autoencoder (paper III-D, Table II, Fig 9).

Protocol
--------
Table II is computed under both readings of III-D (:func:`reading_unit`,
:func:`summarise_readings`): *in sample*, every walking trial imputed by the autoencoders of
Table I, trained on all of them as III-B trains; *held out*, every walking trial imputed by
the autoencoders of its leave-one-trial-out fold, in the fold's normalisation. Fig 9's
chain (:func:`run_imputation`) uses the held-out split of ``imputation.test_trials``: the
walking dataset is split by trial (:func:`heldout_split`), the autoencoder is trained on
the other trials' sequences (the ``heldout_autoencoder`` rule: the same settings as every
other autoencoder) and the normalisation map is refitted on those training sequences only,
so nothing of the test trial enters training, not even its mean.

Imputation is per frame (no time information, as the paper says). For one frame
``x = x_J ∪ x_J̄`` (observed J, missing J̄, normalised):

1. the missing values are initialised with the training mean of their channels -- which
   is exactly 0 in normalised space, because the normaliser's offset is the training
   mean (``imputation.init = mean``);
2. the frame goes through the autoencoder in eval mode, i.e. with the first layer's
   weights scaled by (1 − p) (the paper: "the former is not corrupted, necessitating an
   adaption of the weights by a factor of 1 − p"); the outputs of the observed joints
   are discarded, those of the missing joints replace the current values;
3. step 2 is repeated ``k`` times (``imputation.steps``, the paper's k = 4).

The observed joints are never changed. The error after every step (step 0 = the
initialisation, which is the mean imputer) is recorded.

Errors are Table II's "MSE ± SD of the joint angle in radians": per missing joint, the mean
and the standard deviation over the test frames of the squared error in radians (as in
:mod:`aedmp.experiments.metrics`, unit rad²).

Reference imputers, fitted on the same training frames:

* ``mean``: the training mean of each missing channel;
* ``pca_lstsq``: PCA of the training frames (``pca.n_components`` components, as the
  PCA-DMP baseline and the 5-d latent space); the scores are the least-squares solution on
  the observed coordinates, ``s = argmin ‖(x_J − μ_J) − V_Jᵀ s‖²``, and the missing values
  ``μ_J̄ + V_J̄ᵀ s`` -- the conditional mean of a Gaussian with the PCA covariance in the
  noise-free limit, and the fixed point of iterative PCA reconstruction;
* ``pca_iterative``: the same iterative scheme as the autoencoder (k steps) with the PCA
  reconstruction ``μ + VᵀV(x − μ)`` in place of the autoencoder.

Joint names (Table II) and how they were checked against the ASF
--------------------------------------------------------------------
Right leg: ``rfemur.rx, rfemur.ry, rfemur.rz, rtibia.rx`` = hip pitch, yaw, roll, knee
pitch. Left arm: ``lhumerus.rx, lhumerus.ry, lhumerus.rz, lradius.rx`` = shoulder pitch,
yaw, roll, elbow pitch. The naming rule is the bone-local axes of the ASF: ``rx`` = pitch
(rotation about the bone's local x axis), ``ry`` = yaw (local y), ``rz`` = roll (local z).
:func:`joint_naming_check` verifies it on the subject's ASF with the forward-kinematics
convention of :mod:`aedmp.data.skeleton` (local frame ``C = euler(axis)``, its columns the
local axes in world coordinates, CMU world: x = subject's left, y = up, z = forward):

* the local y axis of both 3-dof bones (femur, humerus) is parallel to the bone's
  direction, so ``ry`` is the twist about the long axis (hip/shoulder internal-external
  rotation) and ``rx``/``rz`` are the two swing axes perpendicular to it;
* for the femur the local x axis lies within 20° of the world mediolateral axis (ASF
  ``axis 0 0 -20``), so hip pitch is flexion/extension in the sagittal plane and hip roll
  (about the antero-posterior axis) is ab/adduction;
* tibia and radius are hinges whose only dof is ``rx`` (ASF limits −10°..170°), so knee
  and elbow pitch are the joints' flexion.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from aedmp.data.preprocess import Dataset, Normaliser, take_sequences
from aedmp.experiments import paper
from aedmp.experiments.metrics import mean_sd, seed_summary
from aedmp.models.pca import PCA
from aedmp.tables import csv_table, latex_table, markdown_table

#: Table II's cases: channel -> the paper's joint name (keys of ``paper.TABLE2``).
CASES: dict[str, dict[str, str]] = {
    "right_leg": {
        "rfemur.rx": "hip pitch",
        "rfemur.ry": "hip yaw",
        "rfemur.rz": "hip roll",
        "rtibia.rx": "knee pitch",
    },
    "left_arm": {
        "lhumerus.rx": "shoulder pitch",
        "lhumerus.ry": "shoulder yaw",
        "lhumerus.rz": "shoulder roll",
        "lradius.rx": "elbow pitch",
    },
}
#: The naming rule checked by :func:`joint_naming_check`: dof -> angle name.
DOF_ANGLE = {"rx": "pitch", "ry": "yaw", "rz": "roll"}
WORLD_AXES = (
    "mediolateral (x, subject's left)",
    "vertical (y, up)",
    "antero-posterior (z, forward)",
)

Reconstructor = Callable[[np.ndarray], np.ndarray]


# ----------------------------------------------------------------------------- test split


def heldout_split(dataset: Dataset, test_trials: Sequence[str]) -> tuple[Dataset, Dataset]:
    """Split a dataset by trial into (train, test).

    The normalisation map is refitted on the training sequences only and applied to both,
    so that the test trials influence nothing the models learn. Raises KeyError naming a
    test trial the dataset lacks, ValueError if no training sequence would remain.
    """
    test_trials = list(test_trials)
    test_idx = np.concatenate([dataset.sequences_of(t) for t in test_trials])
    train_idx = np.setdiff1d(np.arange(len(dataset.sequence_trials)), test_idx)
    if train_idx.size == 0:
        raise ValueError(
            f"dataset {dataset.name!r}: no sequence left for training after holding out {test_trials}"
        )
    normaliser = Normaliser().fit(dataset.radians[train_idx])
    train_trials = sorted({dataset.sequence_trials[i] for i in train_idx})
    common = {
        "source_dataset": dataset.name,
        "test_trials": test_trials,
        "train_trials": train_trials,
        "channels": list(dataset.channels),
        "n_channels": len(dataset.channels),
        "segmentation": dataset.meta.get("segmentation"),
        "frames_after": dataset.meta.get("frames_after", int(dataset.sequences.shape[1])),
        "dropped_low_variance_channels": dataset.meta.get("dropped_low_variance_channels"),
        "normalisation": {
            "formula": "x_norm = (x_rad - offset) / scale",
            "fitted_on": "the training sequences only (test trials excluded)",
            "offset": dict(zip(dataset.channels, normaliser.offset_.tolist())),
            "scale": dict(zip(dataset.channels, normaliser.scale_.tolist())),
        },
        "angle_unit": "rad",
        "note": "held-out split by trial: no sequence of a test trial is in the training part",
    }
    parts = {"train": (train_idx, train_trials), "test": (test_idx, test_trials)}
    return tuple(
        take_sequences(
            dataset,
            idx,
            f"{dataset.name}_{part}",
            normaliser,
            {
                **common,
                "dataset": f"{dataset.name}_{part}",
                "part": part,
                "trials_used": trials,
                "sequence_trials": [dataset.sequence_trials[i] for i in idx],
                "n_sequences": int(idx.size),
            },
        )
        for part, (idx, trials) in parts.items()
    )


# ----------------------------------------------------------------------------- imputers


def impute_iterative(
    reconstruct: Reconstructor,
    x: np.ndarray,
    missing: Sequence[int],
    steps: int,
    init: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Iterative imputation of the columns ``missing`` of frames ``x`` (n, D).

    The missing entries of ``x`` are ignored: they start at ``init`` (a scalar or one value
    per missing column; 0 = the training mean in normalised space), then ``steps`` times
    the frames go through ``reconstruct`` ((n, D) -> (n, D)) and the missing columns take
    the output's values. Returns every state, shape (steps + 1, n, D): [0] the
    initialisation, [s] after step s. Observed columns are copied from ``x`` unchanged.
    """
    x = np.asarray(x, dtype=np.float64)
    missing = np.asarray(missing, dtype=int)
    if steps < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    state = x.copy()
    state[:, missing] = np.broadcast_to(
        np.asarray(init, dtype=np.float64), (x.shape[0], missing.size)
    )
    states = [state.copy()]
    for _ in range(steps):
        out = np.asarray(reconstruct(state), dtype=np.float64)
        if out.shape != state.shape:
            raise ValueError(f"reconstruct returned shape {out.shape}, expected {state.shape}")
        state = state.copy()
        state[:, missing] = out[:, missing]
        states.append(state)
    return np.stack(states)


def autoencoder_reconstructor(autoencoder) -> Reconstructor:
    """(n, D) normalised frames -> the autoencoder's reconstruction, in eval mode (the
    paper's (1 − p) scaling of the first layer), float64, without gradients."""
    import torch

    autoencoder.eval()

    def reconstruct(frames: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = torch.as_tensor(frames, dtype=torch.float64)
            return autoencoder.decode(autoencoder.encode(x)).numpy()

    return reconstruct


def pca_reconstructor(pca: PCA) -> Reconstructor:
    """Projection onto the PCA subspace: ``μ + VᵀV(x − μ)``."""
    return lambda frames: pca.inverse_transform(pca.transform(frames))


def mean_impute(train_frames: np.ndarray, x: np.ndarray, missing: Sequence[int]) -> np.ndarray:
    """Missing columns of ``x`` (n, D) set to the training frames' (m, D) channel means."""
    out = np.array(x, dtype=np.float64, copy=True)
    missing = np.asarray(missing, dtype=int)
    out[:, missing] = np.asarray(train_frames, dtype=np.float64).mean(axis=0)[missing]
    return out


def pca_impute(pca: PCA, x: np.ndarray, missing: Sequence[int]) -> np.ndarray:
    """Least-squares PCA imputation (module docstring); exact for frames in the subspace
    when the observed coordinates determine the scores (V_J of full column rank)."""
    x = np.asarray(x, dtype=np.float64)
    missing = np.asarray(missing, dtype=int)
    observed = np.setdiff1d(np.arange(x.shape[1]), missing)
    basis = pca.components_  # (k, D)
    scores, *_ = np.linalg.lstsq(
        basis[:, observed].T, (x[:, observed] - pca.mean_[observed]).T, rcond=None
    )
    out = x.copy()
    out[:, missing] = (scores.T @ basis[:, missing]) + pca.mean_[missing]
    return out


def reference_imputations(
    train_frames: np.ndarray, pca: PCA, x: np.ndarray, missing: Sequence[int], steps: int
) -> dict[str, np.ndarray]:
    """Table II's reference imputers (module docstring) on frames ``x`` (n, D), fitted on
    the normalised training frames (m, D) and ``pca``: name -> imputed frames (n, D)."""
    return {
        "mean": mean_impute(train_frames, x, missing),
        "pca_lstsq": pca_impute(pca, x, missing),
        "pca_iterative": impute_iterative(pca_reconstructor(pca), x, missing, steps, init=0.0)[-1],
    }


# ----------------------------------------------------------------------------- errors


def per_joint_errors(
    truth_rad: np.ndarray, pred_rad: np.ndarray, columns: Sequence[int], channels: Sequence[str]
) -> dict[str, dict]:
    """Per column: MSE and SD over frames of the squared error (rad²), and n frames."""
    err = (
        np.asarray(truth_rad, dtype=np.float64)[:, columns]
        - np.asarray(pred_rad, dtype=np.float64)[:, columns]
    ) ** 2
    return {
        channels[c]: {
            "mse": float(err[:, j].mean()),
            "sd": float(err[:, j].std()),
            "n_frames": int(err.shape[0]),
        }
        for j, c in enumerate(columns)
    }


def _case_summary(per_joint: Mapping[str, dict]) -> dict:
    return {
        "mse_mean_over_joints": float(np.mean([v["mse"] for v in per_joint.values()])),
        "per_joint": dict(per_joint),
    }


# ----------------------------------------------------------------------------- ASF check


def dof_axes(skeleton, bone: str) -> dict[str, dict]:
    """The world-coordinate axis each dof of ``bone`` rotates about in the rest pose,
    its cosine with the bone's direction and the nearest world axis."""
    from aedmp.data.skeleton import euler_matrix

    b = skeleton.bones[bone]
    axis_angles = (
        np.deg2rad(b.axis) if skeleton.angle_unit == "deg" else np.asarray(b.axis, dtype=np.float64)
    )
    frame = euler_matrix(axis_angles, b.axis_order)  # columns: the local axes in world coordinates
    direction = np.asarray(b.direction, dtype=np.float64)
    direction = direction / np.linalg.norm(direction)
    out = {}
    for dof in b.dof:
        axis = frame[:, "xyz".index(dof[-1])]
        out[dof] = {
            "axis_world": axis.round(6).tolist(),
            "abs_cos_with_bone_direction": float(abs(axis @ direction)),
            "nearest_world_axis": WORLD_AXES[int(np.argmax(np.abs(axis)))],
            "angle_to_nearest_world_axis_deg": float(
                np.degrees(np.arccos(min(1.0, np.max(np.abs(axis)))))
            ),
        }
    return out


def joint_naming_check(skeleton, cases: Mapping[str, Mapping[str, str]] = CASES) -> dict:
    """Check Table II's joint names against the ASF's local axes (module docstring).

    A name is consistent when its angle word follows ``DOF_ANGLE`` and, for bones with
    three dofs, ``ry`` is the twist about the long axis (|cos| > 0.9 with the direction),
    for one-dof bones the dof is ``rx`` (a hinge's flexion).
    """
    report, all_ok = {}, True
    for case, joints in cases.items():
        report[case] = {}
        for channel, name in joints.items():
            bone, dof = channel.split(".")
            axes = dof_axes(skeleton, bone)
            n_dof = len(skeleton.bones[bone].dof)
            word_ok = name.split()[-1] == DOF_ANGLE[dof]
            if n_dof == 1:
                role = "hinge flexion (the bone's only dof)"
                role_ok = dof == "rx"
            elif dof == "ry":
                role = "twist about the bone's long axis"
                role_ok = axes[dof]["abs_cos_with_bone_direction"] > 0.9
            else:
                role = "swing about an axis perpendicular to the bone"
                role_ok = axes[dof]["abs_cos_with_bone_direction"] < 0.5
            ok = bool(word_ok and role_ok)
            all_ok &= ok
            report[case][channel] = {
                "name": name,
                "bone_dofs": list(skeleton.bones[bone].dof),
                "role": role,
                **axes[dof],
                "consistent": ok,
            }
    return {
        "rule": "rx = pitch, ry = yaw, rz = roll about the bone's local (ASF axis) frame; "
        "ry of a 3-dof bone is the long axis; a 1-dof bone's rx is its flexion",
        "all_consistent": bool(all_ok),
        "cases": report,
    }


# ----------------------------------------------------------------------------- experiment


def run_case(
    train: Dataset,
    test: Dataset,
    reconstructors: Mapping[int, Reconstructor],
    case: str,
    *,
    steps: int,
    pca: PCA,
    figure_frames: Sequence[int],
) -> tuple[dict, dict]:
    """One case of Table II for every seed's autoencoder (``reconstructors``: seed -> f).

    Returns (metrics, arrays); arrays hold the first seed's states for the Fig 9 frames.
    """
    channels = list(test.channels)
    names = CASES[case]
    missing = [channels.index(c) for c in names]
    x = test.sequences.reshape(-1, len(channels))
    truth = test.radians.reshape(-1, len(channels))
    train_frames = train.sequences.reshape(-1, len(channels))

    per_seed, states_first = {}, None
    for seed, reconstruct in reconstructors.items():
        states = impute_iterative(reconstruct, x, missing, steps, init=0.0)
        states_rad = test.to_radians(states)
        per_step = [per_joint_errors(truth, s, missing, channels) for s in states_rad]
        per_seed[seed] = {
            "final": per_step[-1],
            "per_step_mse": {c: [p[c]["mse"] for p in per_step] for c in names},
            "per_step_mse_mean_over_joints": [
                float(np.mean([p[c]["mse"] for c in names])) for p in per_step
            ],
            "observed_unchanged": bool(
                np.array_equal(
                    np.delete(states[-1], missing, axis=1), np.delete(x, missing, axis=1)
                )
            ),
        }
        if states_first is None:
            states_first = states_rad

    seeds = list(per_seed)
    ours = {
        c: {
            **seed_summary([per_seed[s]["final"][c] for s in seeds]),
            "per_step_mse": np.mean(
                [per_seed[s]["per_step_mse"][c] for s in seeds], axis=0
            ).tolist(),
        }
        for c in names
    }

    baselines = {
        name: per_joint_errors(truth, test.to_radians(fill), missing, channels)
        for name, fill in reference_imputations(train_frames, pca, x, missing, steps).items()
    }

    metrics = {
        "channels": list(names),
        "joint_names": dict(names),
        "dae": _case_summary(ours),
        "dae_per_seed": {str(s): v for s, v in per_seed.items()},
        "baselines": {k: _case_summary(v) for k, v in baselines.items()},
        "paper": {c: dict(zip(("mse", "sd"), paper.TABLE2[case][n])) for c, n in names.items()},
        "n_test_frames": int(x.shape[0]),
    }

    frames = np.asarray(figure_frames, dtype=int)
    flat_full = test.full_radians.reshape(-1, len(test.all_channels))
    if frames.size and (frames.min() < 0 or frames.max() >= x.shape[0]):
        raise ValueError(f"figure frames {frames.tolist()} outside the {x.shape[0]} test frames")
    full_cols = [test.all_channels.index(c) for c in channels]
    steps_rad = states_first[:, frames]  # (S+1, n_fig, D)
    steps_full = np.repeat(flat_full[frames][None], steps_rad.shape[0], axis=0)
    steps_full[..., full_cols] = steps_rad
    arrays = {
        f"{case}_steps_rad": steps_rad,
        f"{case}_truth_rad": truth[frames],
        f"{case}_steps_full_rad": steps_full,
        f"{case}_truth_full_rad": flat_full[frames],
        f"{case}_missing_channels": np.asarray(list(names)),
        f"{case}_missing_columns": np.asarray(missing),
        f"{case}_per_step_mse": np.asarray([per_seed[seeds[0]]["per_step_mse"][c] for c in names]),
    }
    return metrics, arrays


def run_imputation(
    train: Dataset,
    test: Dataset,
    autoencoders: Mapping[int, object],
    *,
    steps: int,
    pca_components: int,
    figure_frames: Sequence[int],
) -> tuple[dict, dict]:
    """Both cases of Table II; ``autoencoders``: seed -> trained (held-out) autoencoder."""
    overlap = set(train.sequence_trials) & set(test.sequence_trials)
    if overlap:
        raise ValueError(f"test trials {sorted(overlap)} are also in the training data")
    reconstructors = {int(s): autoencoder_reconstructor(a) for s, a in autoencoders.items()}
    pca = PCA(pca_components).fit(train.sequences.reshape(-1, len(train.channels)))
    metrics: dict = {"cases": {}}
    arrays: dict = {
        "channels": np.asarray(test.channels),
        "all_channels": np.asarray(test.all_channels),
        "figure_frames": np.asarray(figure_frames, dtype=int),
        "steps": np.arange(steps + 1),
        "figure_seed": np.asarray(next(iter(reconstructors))),
    }
    for case in CASES:
        m, a = run_case(
            train, test, reconstructors, case, steps=steps, pca=pca, figure_frames=figure_frames
        )
        metrics["cases"][case] = m
        arrays.update(a)
    metrics["pca_explained_variance_ratio"] = pca.explained_variance_ratio_.tolist()
    return metrics, arrays


# ----------------------------------------------------------------------------- Table II

#: Table II's reference imputers, in its column order (each an ``_mse`` and an ``_sd`` column).
TABLE2_BASELINES = ("mean", "pca_lstsq", "pca_iterative")


def _pm(mse: float, sd: float | None, pm: str = " ± ") -> str:
    """An MSE and its SD (rad²) in 10⁻³ rad²; the MSE alone where there is no SD."""
    return f"{mse / 1e-3:.2f}" if sd is None else f"{mse / 1e-3:.2f}{pm}{sd / 1e-3:.2f}"


# ----------------------------------------------------------------------------- two readings
#
# Table II under the paper's two possible protocols (issue 25, item 3). III-D says only that
# four joints were "removed ... to generate two time sequences of testing data":
#
# * ``in_sample``: the test sequence is one of the autoencoder's training sequences, as
#   III-B trains (the walking models of Table I, trained on every walking trial);
# * ``held_out``: the test trial is left out of training (the leave-one-trial-out fold
#   models of the generalisation stage, each fold's test sequence in that fold's own
#   normalisation).
#
# One *unit* is one (test trial, seed) pair: the imputation MSE of that trial's frames by that
# seed's autoencoder. The reference imputers (channel mean, PCA) are deterministic given the
# training frames, so they have one value per test trial.

READINGS = ("in_sample", "held_out")
#: Table II's models: the DAE, then the reference imputers (``TABLE2_BASELINES``).
READING_MODELS = ("dae", *TABLE2_BASELINES)
#: The joint-set row of a case (the mean over its four joints) in the readings table.
ALL_JOINTS = "all four"


def check_reading(reading: str, test_trial: str, train_trials: Sequence[str]) -> None:
    """Raise ValueError unless the model's recorded training trials fit the reading:
    ``in_sample`` trains on the test trial, ``held_out`` does not."""
    if reading not in READINGS:
        raise ValueError(f"unknown Table II reading {reading!r} (one of {', '.join(READINGS)})")
    trained_on = test_trial in set(train_trials)
    if reading == "in_sample" and not trained_on:
        raise ValueError(f"in-sample unit of {test_trial}: the model was not trained on it")
    if reading == "held_out" and trained_on:
        raise ValueError(f"held-out unit of {test_trial}: the model was trained on it")


def case_errors(
    train: Dataset,
    test: Dataset,
    reconstructors: Mapping[int, Reconstructor],
    *,
    steps: int,
    pca: PCA,
) -> dict:
    """Every Table II model's error on one test set, both cases.

    ``train``: the reference imputers' training sequences (:func:`run_case`); ``test``: the
    test trial's sequences in the same normalisation; ``reconstructors``: seed ->
    autoencoder. Returns ``{case: {"dae": {seed: entry}, baseline: entry}}``, an
    entry being ``{"mse": mean over the case's joints, "per_joint": {channel: mse}}`` in rad²
    (mean over the test frames of the squared joint-angle error).
    """

    def entry(per_joint: Mapping[str, dict]) -> dict:
        mses = {c: v["mse"] for c, v in per_joint.items()}
        return {"mse": float(np.mean(list(mses.values()))), "per_joint": mses}

    out = {}
    for case in CASES:
        m, _ = run_case(train, test, reconstructors, case, steps=steps, pca=pca, figure_frames=())
        out[case] = {
            "dae": {int(s): entry(v["final"]) for s, v in m["dae_per_seed"].items()},
            **{name: entry(v["per_joint"]) for name, v in m["baselines"].items()},
        }
    return out


def reading_unit(
    reading: str,
    test_trial: str,
    train: Dataset,
    test: Dataset,
    autoencoders: Mapping[int, object],
    train_trials: Mapping[int, Sequence[str]],
    *,
    steps: int,
    pca_components: int,
) -> dict:
    """One test trial of one reading: every seed's DAE and the reference imputers.

    ``train``: the training sequences (the reference imputers are fitted on its frames);
    ``test``: the test trial's sequences, normalised like ``train``; ``autoencoders``: seed ->
    model; ``train_trials``: seed -> the trials that model's checkpoint records it was
    trained on, checked against the reading (:func:`check_reading`).
    """
    if set(test.sequence_trials) != {test_trial}:
        raise ValueError(
            f"test set of {test_trial} holds trials {sorted(set(test.sequence_trials))}"
        )
    if set(autoencoders) != set(train_trials):
        raise ValueError(
            f"seeds {sorted(autoencoders)} without recorded training trials {sorted(train_trials)}"
        )
    for seed in autoencoders:
        check_reading(reading, test_trial, train_trials[seed])
    check_reading(reading, test_trial, train.sequence_trials)
    frames = train.sequences.reshape(-1, len(train.channels))
    pca = PCA(pca_components).fit(frames)
    reconstructors = {int(s): autoencoder_reconstructor(a) for s, a in autoencoders.items()}
    return {
        "reading": reading,
        "test_trial": test_trial,
        "seeds": [int(s) for s in autoencoders],
        "train_trials": {str(s): sorted(set(t)) for s, t in train_trials.items()},
        "n_test_frames": int(test.sequences.shape[0] * test.sequences.shape[1]),
        "cases": case_errors(train, test, reconstructors, steps=steps, pca=pca),
    }


def summarise_readings(units: Sequence[Mapping]) -> list[dict]:
    """The readings table: one row per reading × case × joint (each of the four, then
    :data:`ALL_JOINTS`, the mean over them).

    ``dae_mse``/``dae_sd``: mean and SD (ddof 1) over the n = folds × seeds units of the
    unit MSE; the reference imputers' over the folds (``n_folds``; one value per test
    trial). ``paper_mse``/``paper_sd``: Table II's values (for the joint set the mean of its
    four MSEs; no SD, the paper gives none). Every unit is re-checked against its reading.
    Raises ValueError on mixed seed sets within a reading.
    """
    rows = []
    for reading in READINGS:
        mine = [u for u in units if u["reading"] == reading]
        if not mine:
            continue
        for u in mine:
            for seed in u["seeds"]:
                check_reading(reading, u["test_trial"], u["train_trials"][str(seed)])
        seed_sets = {tuple(u["seeds"]) for u in mine}
        if len(seed_sets) != 1:
            raise ValueError(f"{reading}: test trials with different seeds {sorted(seed_sets)}")
        seeds = list(seed_sets.pop())
        for case, names in CASES.items():
            paper_joint = {c: paper.TABLE2[case][n] for c, n in names.items()}
            for channel in [*names, ALL_JOINTS]:

                def value(e: Mapping, channel: str = channel) -> float:
                    return e["mse"] if channel == ALL_JOINTS else e["per_joint"][channel]

                row = {
                    "reading": reading,
                    "case": case,
                    "joint": names.get(channel, ALL_JOINTS),
                    "channel": "" if channel == ALL_JOINTS else channel,
                    "n_folds": len(mine),
                    "n_seeds": len(seeds),
                    "n": len(mine) * len(seeds),
                }
                dae = [value(u["cases"][case]["dae"][s]) for u in mine for s in seeds]
                row["dae_mse"], row["dae_sd"] = mean_sd(dae)
                for model in TABLE2_BASELINES:
                    row[f"{model}_mse"], row[f"{model}_sd"] = mean_sd(
                        [value(u["cases"][case][model]) for u in mine]
                    )
                if channel == ALL_JOINTS:
                    row["paper_mse"] = float(np.mean([v[0] for v in paper_joint.values()]))
                    row["paper_sd"] = None
                else:
                    row["paper_mse"], row["paper_sd"] = paper_joint[channel]
                rows.append(row)
    return rows


READINGS_COLUMNS = ["reading", "case", "joint", "channel", "n_folds", "n_seeds", "n"] + [
    f"{name}_{stat}" for name in (*READING_MODELS, "paper") for stat in ("mse", "sd")
]


def readings_to_csv(rows: Sequence[dict]) -> str:
    """Errors in rad², 4 significant digits; a missing value (None: the joint set's paper SD) empty."""
    return csv_table(
        rows,
        READINGS_COLUMNS,
        lambda v: "" if v is None else f"{v:.4g}" if isinstance(v, float) else v,
    )


def readings_to_markdown(rows: Sequence[dict], note: str = "") -> str:
    """Both readings side by side, one row per joint, errors in 10⁻³ rad²."""
    by = {(r["reading"], r["case"], r["joint"]): r for r in rows}
    readings = [g for g in READINGS if any(r["reading"] == g for r in rows)]
    head = ["limb", "joint", "paper"]
    for g in (g.replace("_", " ") for g in readings):
        head += [f"DAE {g} (n)", f"mean {g}", f"PCA iter. {g}"]
    body = []
    for case, names in CASES.items():
        for joint in [*names.values(), ALL_JOINTS]:
            first = by.get((readings[0], case, joint)) if readings else None
            if first is None:
                continue
            row = [case.replace("_", " "), joint, _pm(first["paper_mse"], first["paper_sd"])]
            for g in readings:
                r = by[(g, case, joint)]
                row += [
                    f"{_pm(r['dae_mse'], r['dae_sd'])} ({r['n']})",
                    _pm(r["mean_mse"], r["mean_sd"]),
                    _pm(r["pca_iterative_mse"], r["pca_iterative_sd"]),
                ]
            body.append(row)
    caption = (
        "Table II under both readings: imputation MSE (10⁻³ rad²), ours mean ± SD over the n "
        "(test trial, seed) units; the paper's ± is its SD over frames.\n"
    )
    return caption + (note + "\n" if note else "") + "\n" + markdown_table(head, body)


def readings_to_latex(rows: Sequence[dict]) -> str:
    def cell(mse: float, sd: float | None) -> str:
        return "$" + _pm(mse, sd, r" \pm ") + "$"

    head = ["reading", "limb", "joint", "$n$", "DAE (ours)", "mean", "PCA (iter.)", "paper"]
    body = [
        [
            r["reading"].replace("_", " "),
            r["case"].replace("_", " "),
            r["joint"],
            str(r["n"]),
            cell(r["dae_mse"], r["dae_sd"]),
            cell(r["mean_mse"], r["mean_sd"]),
            cell(r["pca_iterative_mse"], r["pca_iterative_sd"]),
            cell(r["paper_mse"], r["paper_sd"]),
        ]
        for r in rows
    ]
    return latex_table(head, body, "lllrcccc") + "% errors in 10^{-3} rad^2\n"

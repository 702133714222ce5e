"""Missing-joint imputation with the denoising autoencoder (paper III-D, Table II, Fig 9).

Protocol
--------
Test data are sequences of trials the autoencoder never saw: the walking dataset is split
by trial (:func:`heldout_split`, ``imputation.test_trials``), the autoencoder is trained on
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

import csv
import io
import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from aedmp.data.preprocess import Dataset, Normaliser, take_sequences
from aedmp.experiments import paper
from aedmp.models.pca import PCA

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
    train_idx = np.array(
        [i for i in range(len(dataset.sequence_trials)) if i not in set(test_idx.tolist())],
        dtype=int,
    )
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
    train = take_sequences(
        dataset,
        train_idx,
        f"{dataset.name}_train",
        normaliser,
        {
            **common,
            "dataset": f"{dataset.name}_train",
            "part": "train",
            "trials_used": train_trials,
            "sequence_trials": [dataset.sequence_trials[i] for i in train_idx],
            "n_sequences": int(train_idx.size),
        },
    )
    test = take_sequences(
        dataset,
        test_idx,
        f"{dataset.name}_test",
        normaliser,
        {
            **common,
            "dataset": f"{dataset.name}_test",
            "part": "test",
            "trials_used": test_trials,
            "sequence_trials": [dataset.sequence_trials[i] for i in test_idx],
            "n_sequences": int(test_idx.size),
        },
    )
    return train, test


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
    ours = {}
    for c in names:
        mses = np.array([per_seed[s]["final"][c]["mse"] for s in seeds])
        ours[c] = {
            "mse": float(mses.mean()),
            "sd": float(np.mean([per_seed[s]["final"][c]["sd"] for s in seeds])),
            "seed_spread": float(mses.std(ddof=1)) if len(mses) > 1 else 0.0,
            "per_seed_mse": mses.tolist(),
            "per_step_mse": np.mean(
                [per_seed[s]["per_step_mse"][c] for s in seeds], axis=0
            ).tolist(),
        }

    mean_pred = test.to_radians(mean_impute(train_frames, x, missing))
    pca_pred = test.to_radians(pca_impute(pca, x, missing))
    pca_iter = test.to_radians(
        impute_iterative(pca_reconstructor(pca), x, missing, steps, init=0.0)[-1]
    )
    baselines = {
        "mean": per_joint_errors(truth, mean_pred, missing, channels),
        "pca_lstsq": per_joint_errors(truth, pca_pred, missing, channels),
        "pca_iterative": per_joint_errors(truth, pca_iter, missing, channels),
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
        f"{case}_per_step_mse": np.asarray(
            [[p for p in per_seed[seeds[0]]["per_step_mse"][c]] for c in names]
        ),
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

#: Table II's baselines, in its column order (each an ``_mse`` and an ``_sd`` column).
TABLE2_BASELINES = ("mean", "pca_lstsq", "pca_iterative")
TABLE2_COLUMNS = ["case", "joint", "channel", "dae_mse", "dae_sd", "dae_seed_spread"] + [
    f"{name}_{stat}" for name in (*TABLE2_BASELINES, "paper") for stat in ("mse", "sd")
]


def table2_rows(metrics: Mapping) -> list[dict]:
    rows = []
    for case, m in metrics["cases"].items():
        for channel, name in m["joint_names"].items():
            ours = m["dae"]["per_joint"][channel]
            values = {k: m["baselines"][k]["per_joint"][channel] for k in TABLE2_BASELINES}
            values["paper"] = m["paper"][channel]
            row = {"case": case, "joint": name, "channel": channel}
            row |= {f"dae_{k}": ours[k] for k in ("mse", "sd", "seed_spread")}
            for k, v in values.items():
                row[f"{k}_mse"], row[f"{k}_sd"] = v["mse"], v["sd"]
            rows.append(row)
    return rows


def rows_to_csv(rows: Sequence[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=TABLE2_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in row.items()})
    return buf.getvalue()


def _pm(mse: float, sd: float, unit: float = 1e-3) -> str:
    return f"{mse / unit:.2f} ± {sd / unit:.2f}"


def rows_to_markdown(rows: Sequence[dict], note: str = "") -> str:
    """Paper's layout (one row per joint), errors in 10⁻³ rad², ours beside the paper's."""
    head = (
        "| limb | joint | channel | DAE imputation (ours) | channel mean | PCA, least squares | PCA, iterative | paper |\n"
        "|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        spread = f" (±{r['dae_seed_spread'] / 1e-3:.2f} over seeds)" if r["dae_seed_spread"] else ""
        lines.append(
            f"| {r['case'].replace('_', ' ')} | {r['joint']} | `{r['channel']}` | "
            f"{_pm(r['dae_mse'], r['dae_sd'])}{spread} | {_pm(r['mean_mse'], r['mean_sd'])} | "
            f"{_pm(r['pca_lstsq_mse'], r['pca_lstsq_sd'])} | {_pm(r['pca_iterative_mse'], r['pca_iterative_sd'])} | "
            f"{_pm(r['paper_mse'], r['paper_sd'])} |"
        )
    caption = "Table II: missing-joint imputation, MSE ± SD of the squared joint-angle error (10⁻³ rad²).\n"
    return caption + (note + "\n" if note else "") + "\n" + head + "\n".join(lines) + "\n"


def rows_to_latex(rows: Sequence[dict]) -> str:
    def sci(x: float) -> str:
        if x == 0 or math.isnan(x):
            return "0" if x == 0 else "--"
        exp = int(math.floor(math.log10(abs(x))))
        return f"{x / 10**exp:.2g}\\cdot 10^{{{exp}}}"

    def cell(mse: float, sd: float) -> str:
        return f"${sci(mse)} \\pm {sci(sd)}$"

    lines = [
        "\\begin{tabular}{llccccc}",
        "\\hline",
        "limb & joint & DAE (ours) & mean & PCA (lstsq) & PCA (iter.) & paper \\\\",
        "\\hline",
    ]
    for r in rows:
        lines.append(
            f"{r['case'].replace('_', ' ')} & {r['joint']} & {cell(r['dae_mse'], r['dae_sd'])} & "
            f"{cell(r['mean_mse'], r['mean_sd'])} & {cell(r['pca_lstsq_mse'], r['pca_lstsq_sd'])} & "
            f"{cell(r['pca_iterative_mse'], r['pca_iterative_sd'])} & {cell(r['paper_mse'], r['paper_sd'])} \\\\"
        )
    lines += ["\\hline", "\\end{tabular}"]
    return "\n".join(lines) + "\n"

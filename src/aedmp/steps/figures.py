"""Workflow steps of the figures stage: load what a rule declares, draw, save.

Every step reads only its rule's inputs, takes every setting from ``params`` (seed,
dpi, view, grid size, frame step ...) and writes ``output.png`` and ``output.pdf`` via
:func:`aedmp.figures.style.save_figure` (atomic, byte-stable). Stick figures need the
subject's ASF: rules declare the evaluation trial's download status file
(``resources/cmu/status/{trial}.json``, an output of ``download_trial``) and the ASF path
is read from it.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from aedmp.atomic import write_json_atomic
from aedmp.data.preprocess import load_dataset
from aedmp.figures import paper_figures, style
from aedmp.figures.stick import StickModel, pose_extent
from aedmp.steps import asf_of_status, load_json, log, params_of

# ---------------------------------------------------------------------------- helpers


def _npz(path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _save(job: SimpleNamespace, fig, dpi: int) -> None:
    png, pdf = style.save_figure(fig, Path(job.output.png).with_suffix(""), dpi=dpi)
    if str(pdf) != str(job.output.pdf):
        raise ValueError(f"rule outputs {job.output.png} and {job.output.pdf} must share a stem")
    log.info("wrote %s and %s", png, pdf)


def stick_for(status_path, dataset=None):
    """StickModel of the trial's subject; channels the dataset dropped get their dataset
    mean (``full_radians``), so that decoded 50-channel frames become whole 62-ch frames."""
    if dataset is None:
        return StickModel.from_asf(asf_of_status(status_path))
    base = dataset.full_radians.reshape(-1, dataset.full_radians.shape[-1]).mean(axis=0)
    return StickModel.from_asf(
        asf_of_status(status_path), base=base, base_channels=dataset.all_channels
    )


# ---------------------------------------------------------------------------- Fig 3-6


def fig3(job: SimpleNamespace) -> None:
    import torch

    from aedmp.models.model_file import load_model_file
    from aedmp.models.training import aedmp_from_checkpoint

    p = params_of(job)
    dataset = load_dataset(job.input.data)
    model = aedmp_from_checkpoint(load_model_file(job.input.model))
    x = torch.as_tensor(dataset.sequences, dtype=torch.float64)
    if model.forcing_weights.shape[0] != x.shape[0]:
        raise ValueError(
            f"model has {model.forcing_weights.shape[0]} demonstrations, dataset {x.shape[0]} sequences"
        )
    with torch.no_grad():
        rollouts = model.reconstruct(x, torch.arange(x.shape[0]))["latent_rollout"].numpy()
    units = [int(u) for u in paper_figures.units_by_variance(rollouts)[:2]]
    grid_a, grid_b, points = paper_figures.latent_grid(rollouts, units, n=p["grid_size"])
    with torch.no_grad():
        decoded = model.autoencoder.decode(torch.as_tensor(points)).numpy()
    stick = stick_for(job.input.status, dataset)
    positions = stick.positions(dataset.to_radians(decoded), dataset.channels)
    eval_index = int(dataset.sequences_of(p["eval_trial"])[0])
    log.info(
        "Fig 3: units %s (1-based %s), grid %s x %s", units, [u + 1 for u in units], grid_a, grid_b
    )
    fig = paper_figures.fig3(
        rollouts,
        units,
        grid_a,
        grid_b,
        positions,
        stick,
        highlight_sequence=rollouts[eval_index],
        view=p["view"],
    )
    _save(job, fig, p["dpi"])


def _latents(runs: dict) -> tuple[dict, dict]:
    """model -> encoder latent and model -> latent DMP rollout of the models' ``.npz``."""
    runs = {model: _npz(path) for model, path in runs.items()}
    return tuple({k: v[key] for k, v in runs.items()} for key in ("latent", "latent_rollout"))


def fig4(job: SimpleNamespace) -> None:
    p = params_of(job)
    latents = _latents({"aedmp_nolambda": job.input.nolambda, "aedmp": job.input.aedmp})
    _save(job, paper_figures.fig4(*latents), p["dpi"])


def fig5(job: SimpleNamespace) -> None:
    p = params_of(job)
    latents = _latents({"aedmp": job.input.aedmp, "noninteg": job.input.noninteg})
    fig, numbers = paper_figures.fig5(*latents, dt=p["dt"])
    _save(job, fig, p["dpi"])
    ours, theirs = (numbers[k]["mean_squared_jerk"] for k in ("aedmp", "noninteg"))
    summary = {
        "claim": "Fig 5: the integrated AE-DMP's latent trajectory of kicking is smoother than the non-integrated model's",
        "measure": "mean squared jerk (third finite difference / dt^3, squared, averaged) of the encoder latent (T, k)",
        **{k: p[k] for k in ("dt", "dataset", "seed")},
        **{k: numbers[k] for k in ("aedmp", "noninteg")},
        "ratio_noninteg_over_aedmp": theirs / ours,
        "aedmp_smoother": ours < theirs,
    }
    log.info("Fig 5 smoothness: AE-DMP %.4g, non-integrated %.4g", ours, theirs)
    write_json_atomic(job.output.smoothness, summary)


def fig6(job: SimpleNamespace) -> None:
    p = params_of(job)
    r2: dict = {}
    for path in job.input.metrics:
        m = load_json(path)
        r2.setdefault(m["model"], {})[m["dataset"]] = m["per_joint_r2"]
    channels: list[str] = []
    for path in job.input.sidecars:  # channel order of the datasets (metrics JSON keys are sorted)
        for c in load_json(path)["channels"]:
            if c not in channels:
                channels.append(c)
    fig = paper_figures.fig6(r2, channels, p["models"], p["movements"])
    _save(job, fig, p["dpi"])


# ---------------------------------------------------------------------------- Fig 7-11


def _strings(a) -> list[str]:
    return [str(x) for x in np.asarray(a).ravel()]


def fig7(job: SimpleNamespace) -> None:
    p = params_of(job)
    g = _npz(job.input.generation)
    kinds = paper_figures.pick_unit_kinds(
        _strings(g["unit_classes"]), g["activity_walking"], g["activity_jogging"]
    )
    log.info("Fig 7 units: %s (classes %s)", kinds, _strings(g["unit_classes"]))
    fig = paper_figures.fig7(
        g["latent_walking"], g["latent_jogging"], kinds, threshold=p["active_threshold"]
    )
    _save(job, fig, p["dpi"])


def _source_walk_index(g: dict) -> int:
    """Position of the generation's source sequence among the walking sequences."""
    matches = [
        i for i, s in enumerate(g["walking_truth_rad"]) if np.array_equal(s, g["source_truth_rad"])
    ]
    if not matches:
        raise ValueError("the source sequence is not among generation.npz's walking sequences")
    return matches[0]


def _generation_poses(job: SimpleNamespace):
    """generation.npz, its stick-figure renderer and channel layout, and the joint positions
    of the first jogging sequence and of the walking sequence the generation started from."""
    g = _npz(job.input.generation)
    stick = stick_for(job.input.status)
    channels = _strings(g["all_channels"])
    walk = _source_walk_index(g)
    jog = stick.positions(g["jogging_full_rad"][0], channels)
    source = stick.positions(g["walking_full_rad"][walk], channels)
    return g, stick, channels, walk, jog, source


def fig8(job: SimpleNamespace) -> None:
    p = params_of(job)
    g, stick, channels, walk, jog, source = _generation_poses(job)
    rows = [
        (f"jogging ({_strings(g['jogging_trials'])[0]})", jog),
        (f"walking ({_strings(g['walking_trials'])[walk]})", source),
    ]
    unit = int(g["generating_unit"])
    for alpha, full in zip(g["alphas"], g["generated_full_rad"]):
        if alpha <= 0 and not p["include_alpha0"]:
            continue
        name = "generated slow jog" if np.isclose(alpha, 1.0) else "interpolation"
        rows.append((f"{name}\nunit {unit + 1}, α = {alpha:.2f}", stick.positions(full, channels)))
    fig = paper_figures.fig8(rows, stick, step=p["frame_step"], view=p["view"])
    _save(job, fig, p["dpi"])


def fig9(job: SimpleNamespace) -> None:
    p = params_of(job)
    z = _npz(job.input.imputation)
    stick = stick_for(job.input.status)
    channels = _strings(z["all_channels"])
    cases = [c for c in p["cases"] if f"{c}_steps_full_rad" in z]
    truth, steps, missing, labels = {}, {}, {}, {}
    for case in cases:
        truth[case] = stick.positions(z[f"{case}_truth_full_rad"], channels)  # (F, J, 3)
        steps[case] = stick.positions(z[f"{case}_steps_full_rad"], channels)  # (S, F, J, 3)
        missing[case] = stick.bones_of_channels(_strings(z[f"{case}_missing_channels"]))
        labels[case] = case.replace("_", " ") + " missing"
    n_steps = steps[cases[0]].shape[0]
    step_labels = ["initial (channel mean)"] + [f"step {k}" for k in range(1, n_steps)]
    frame_labels = [str(int(f)) for f in np.asarray(z["figure_frames"]).ravel()]
    fig = paper_figures.fig9(
        truth,
        steps,
        missing,
        stick,
        step_labels=step_labels,
        view=p["view"],
        case_labels=labels,
        frame_labels=frame_labels,
    )
    _save(job, fig, p["dpi"])


def fig10(job: SimpleNamespace) -> None:
    p = params_of(job)
    z = _npz(job.input.missing_section)
    channels = _strings(z["channels"])
    cols = [channels.index(c) for c in p["channels"]]
    s = int(p["sequence"])
    truth = np.rad2deg(z["truth_rad"][s][:, cols])
    filled = np.rad2deg(z["filled_rad"][s][:, cols])
    labels = [f"{name}\n{c}" for name, c in zip(p["labels"], p["channels"])]
    trial = _strings(z["test_trials"])[s] if "test_trials" in z else "?"
    fig = paper_figures.fig10(truth, filled, int(z["n_observed"]), labels)
    fig.suptitle(f"test trial {trial}", fontsize=7)
    _save(job, fig, p["dpi"])


def fig11(job: SimpleNamespace) -> None:
    p = params_of(job)
    z = _npz(job.input.goal_change)
    units = [int(u) for u in np.asarray(z["units"]).ravel()[:2]]
    shown = paper_figures.goal_selection(z["offset_grid"], p["goals_shown"])
    fig = paper_figures.fig11(
        z["demo_latent"],
        z["rollouts"][shown],
        z["goals"][shown],
        units,
        demo_rollout=z["demo_rollout"] if "demo_rollout" in z else None,
    )
    _save(job, fig, p["dpi"])


# ---------------------------------------------------------------------------- animations


def _animate(job: SimpleNamespace, p: dict, stick, tracks, title: str) -> None:
    """``output.gif`` of ``tracks`` at the rule's ``fps``, ``dpi`` and ``view``
    (:func:`aedmp.figures.animation.animate_tracks`)."""
    from aedmp.figures.animation import animate_tracks

    animate_tracks(
        job.output.gif, stick, tracks, fps=p["fps"], dpi=p["dpi"], view=p["view"], title=title
    )


def _gap(poses, view: str) -> float:
    """Horizontal distance (m) that keeps side-by-side tracks of these poses apart."""
    lo, hi = pose_extent(np.concatenate([np.asarray(x) for x in poses]), view)
    return 1.1 * float(hi[0] - lo[0])


def anim_walk_reconstruction(job: SimpleNamespace) -> None:
    p = params_of(job)
    dataset = load_dataset(job.input.data)
    stick = stick_for(job.input.status, dataset)
    z = _npz(job.input.predictions)
    truth = stick.positions(z["truth_rad"][0], dataset.channels)
    recon = stick.positions(z["prediction_rad"][0], dataset.channels)
    truth_style = {"color": style.TRUTH_COLOR, "linestyle": "--", "linewidth": 1.0, "zorder": 3}
    tracks = [
        {"positions": truth, "label": "recorded (ground truth)", **truth_style},
        {"positions": recon, "label": "AE-DMP reconstruction"},
    ]
    _animate(job, p, stick, tracks, title=f"walking {p['eval_trial']}, seed {p['seed']}")


def anim_slow_jog(job: SimpleNamespace) -> None:
    p = params_of(job)
    g, stick, channels, _, jog, source = _generation_poses(job)
    gen = stick.positions(g["generated_full_rad"][-1], channels)
    gap = _gap([source, gen, jog], p["view"])
    tracks = [
        {"positions": source, "label": "walking (source)", "offset": (-gap, 0.0)},
        {"positions": gen, "label": "generated slow jog", "color": style.PREDICTION_COLOR},
        {"positions": jog, "label": "jogging (training)", "offset": (gap, 0.0), "color": "0.45"},
    ]
    _animate(
        job, p, stick, tracks, title=f"unit {int(g['generating_unit']) + 1} at the jogging level"
    )


def anim_punch_goal_shift(job: SimpleNamespace) -> None:
    p = params_of(job)
    dataset = load_dataset(job.input.data)
    stick = stick_for(job.input.status, dataset)
    z = _npz(job.input.goal_change)
    grid = np.asarray(z["offset_grid"])
    norms = np.linalg.norm(grid, axis=1)
    # The demonstration, and the rollouts of the two most opposite offsets (largest norm,
    # first and last on the grid), side by side.
    far = [int(i) for i in np.flatnonzero(np.isclose(norms, norms.max()))]
    picks = [far[0], far[-1]] if len(far) > 1 else far
    channels = _strings(z["channels"]) if "channels" in z else dataset.channels
    demo = stick.positions(z["truth_rad"], channels)
    poses = [demo] + [stick.positions(z["joint_rad"][i], channels) for i in picks]
    gap = _gap(poses, p["view"])
    tracks = []
    units = [int(u) + 1 for u in np.asarray(z["units"]).ravel()]
    tracks.append({"positions": demo, "label": "demonstration", "color": style.TRUTH_COLOR})
    for k, (i, pos) in enumerate(zip(picks, poses[1:]), start=1):
        d = grid[i]
        tracks.append(
            {
                "positions": pos,
                "offset": (k * gap, 0.0),
                "color": style.PREDICTION_COLOR if k == 1 else "0.3",
                "label": f"goal shifted by ({d[0]:+.2f}, {d[1]:+.2f}) in units {units[0]}, {units[1]}",
            }
        )
    _animate(job, p, stick, tracks, title="punching, shifted latent goals")

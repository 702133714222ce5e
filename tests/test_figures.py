"""Figures: every paper figure draws from small synthetic arrays with labelled axes;
saving is byte-stable; stick figures come from real forward kinematics; Fig 6's grey
scale maps √R² = 1 to black and 0 to white; GIFs are valid multi-frame files."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import AxesImage
from PIL import Image

from aedmp.figures import paper_figures as pf
from aedmp.figures import style
from aedmp.figures.animation import animate_tracks
from aedmp.figures.stick import StickModel, draw_filmstrip, draw_pose, project

T, K = 70, 5


@pytest.fixture(scope="module")
def stick(mirror) -> StickModel:
    return StickModel.from_asf(mirror / "subjects" / "35" / "35.asf")


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(0)


def latent_walk(rng, n=None):
    t = np.linspace(0.0, 1.0, T)
    base = np.stack([0.8 * np.sin(2 * np.pi * 2 * t + k) * 0.6**k for k in range(K)], axis=-1)
    if n is None:
        return base
    return np.stack([base + 0.03 * rng.standard_normal(base.shape) for _ in range(n)])


def walking_poses(stick, n_frames=T):
    """Leg and arm swing of a walk: real FK on a few channels."""
    phase = np.linspace(0, 4 * np.pi, n_frames)
    values = np.stack(
        [
            0.5 * np.sin(phase),
            -0.5 * np.sin(phase),
            0.6 * (1 + np.cos(phase)),
            0.6 * (1 - np.cos(phase)),
            1.2 * np.ones_like(phase),
            1.2 * np.ones_like(phase),
        ],
        axis=-1,
    )
    return stick.positions(
        values, ["lfemur.rx", "rfemur.rx", "ltibia.rx", "rtibia.rx", "lhumerus.rz", "rhumerus.rz"]
    )


def assert_labelled(fig):
    visible = [ax for ax in fig.axes if ax.get_visible() and ax.get_label() != "<colorbar>"]
    assert visible, "figure has no axes"
    for ax in visible:
        # Shared axes label only the outer panels; every panel of a figure must be
        # covered by a label in its row and column.
        row_has_y = any(
            a.get_ylabel() for a in visible if np.isclose(a.get_position().y0, ax.get_position().y0)
        )
        col_has_x = any(
            a.get_xlabel() for a in visible if np.isclose(a.get_position().x0, ax.get_position().x0)
        )
        assert row_has_y, f"no y label in the row of {ax}"
        assert col_has_x, f"no x label in the column of {ax}"
    labels = " ".join(a.get_xlabel() + " " + a.get_ylabel() for a in visible)
    assert "(" in labels, "axis labels carry units in parentheses"


# ---------------------------------------------------------------------------- stick figures


def test_stick_figure_of_real_rest_pose_draws_30_segments(stick):
    import matplotlib.pyplot as plt

    rest = stick.rest_positions()
    assert rest.shape == (31, 3)
    fig, ax = plt.subplots()
    lines = draw_pose(ax, rest, stick.segments, color=stick.segment_colors())
    assert len(stick.segments) == 30 and len(lines) == 30 and len(ax.lines) == 30
    xy = project(rest)
    # Limbs connected: every segment starts where its parent segment ends.
    for line, (a, b) in zip(lines, stick.segments):
        np.testing.assert_allclose(line.get_xydata(), xy[[a, b]])
    # Upright: the head is the highest joint, the feet the lowest, about 1.7 m apart.
    head, toes = stick.joints.index("head"), stick.joints.index("ltoes")
    assert xy[head, 1] == xy[:, 1].max()
    assert 1.4 < xy[head, 1] - xy[:, 1].min() < 2.1
    assert xy[toes, 1] < xy[stick.joints.index("lfemur"), 1]
    # Side view faces right: the toes are in front of (right of) the ankles.
    assert xy[toes, 0] > xy[stick.joints.index("ltibia"), 0]
    plt.close(fig)


def test_root_is_zeroed_and_base_fills_dropped_channels(stick):
    frames = stick.full_frames(np.array([5.0, 0.3]), ["root.tx", "lfemur.rx"])
    col = {c: i for i, c in enumerate(stick.channels)}
    assert frames[col["root.tx"]] == 0.0 and frames[col["lfemur.rx"]] == 0.3
    base = np.full(len(stick.channels), 0.1)
    filled = StickModel(stick.skeleton, base).full_frames(np.array([0.3]), ["lfemur.rx"])
    assert (
        filled[col["lfemur.rx"]] == 0.3
        and filled[col["lhumerus.rz"]] == 0.1
        and filled[col["root.ry"]] == 0.0
    )


def test_missing_limb_segments(stick):
    leg = stick.bones_of_channels(["rfemur.rx", "rfemur.ry", "rfemur.rz", "rtibia.rx"])
    assert [stick.bones[k] for k in leg] == ["rfemur", "rtibia", "rfoot", "rtoes"]


def test_filmstrip_ticks_every_step(stick):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    frames = draw_filmstrip(ax, stick, walking_poses(stick), step=6)
    assert list(frames) == list(range(0, T, 6))
    assert [t.get_text() for t in ax.get_xticklabels()] == [str(f) for f in frames]
    assert len(ax.lines) == 30 * len(frames)
    plt.close(fig)


# ---------------------------------------------------------------------------- figures


def test_fig3(stick, rng):
    latents = latent_walk(rng, 4)
    units = list(pf.units_by_variance(latents)[:2])
    assert units == [0, 1]
    ga, gb, points = pf.latent_grid(latents, units, n=3)
    assert points.shape == (3, 3, K) and np.allclose(points[1, 2, units], [ga[2], gb[1]])
    positions = np.stack(
        [
            np.stack([stick.positions(np.array([a, b]), ["lfemur.rx", "rfemur.rx"]) for a in ga])
            for b in gb
        ]
    )
    fig = pf.fig3(latents, units, ga, gb, positions, stick, highlight_sequence=latents[0])
    assert_labelled(fig)
    assert len(fig.axes[1].lines) == 9 * 30


def test_fig4(rng):
    lat = latent_walk(rng)
    fig = pf.fig4(
        {"aedmp_nolambda": lat, "aedmp": lat[None]},
        {"aedmp_nolambda": lat + 0.1, "aedmp": lat[None] + 0.01},
    )
    assert len(fig.axes) == 4
    assert_labelled(fig)
    assert "unit 1" in fig.axes[0].get_title() and f"unit {K}" in fig.axes[1].get_title()


def test_fig5_smoothness(rng):
    lat = latent_walk(rng)
    jerky = lat + 0.05 * rng.standard_normal(lat.shape)
    fig, numbers = pf.fig5(
        {"aedmp": lat, "noninteg": jerky}, {"aedmp": lat, "noninteg": lat}, dt=1 / 69
    )
    assert_labelled(fig)
    assert numbers["aedmp"]["mean_squared_jerk"] < numbers["noninteg"]["mean_squared_jerk"]
    assert len(numbers["aedmp"]["per_unit"]) == K
    texts = " ".join(ax.get_title() for ax in fig.axes)
    assert f"{numbers['aedmp']['mean_squared_jerk']:.3g}" in texts


def test_fig6_grey_scale_black_is_one_white_is_zero():
    channels = [f"j{i}.rx" for i in range(50)]
    r2 = {
        "aedmp": {"walking": {c: 1.0 for c in channels}, "kicking": {c: -3.0 for c in channels}},
        "dmp": {"walking": {c: 0.25 for c in channels}},
    }
    fig = pf.fig6(r2, channels, ["aedmp", "dmp"], ["walking", "kicking"])
    assert_labelled(fig)
    images = [im for ax in fig.axes for im in ax.get_images() if isinstance(im, AxesImage)]
    assert len(images) == 2
    image = images[0]
    data = image.get_array()
    assert data.shape == (2, 50)
    np.testing.assert_allclose(data[0], 1.0)  # R² = 1 -> √R² = 1
    np.testing.assert_allclose(data[1], 0.0)  # R² < 0 clipped -> 0
    np.testing.assert_allclose(images[1].get_array()[0], 0.5)  # √0.25
    black = image.cmap(image.norm(1.0))[:3]
    white = image.cmap(image.norm(0.0))[:3]
    np.testing.assert_allclose(black, (0, 0, 0), atol=1e-6)
    np.testing.assert_allclose(white, (1, 1, 1), atol=1e-6)
    # Missing data (kicking for DMP) is masked, not shown as 0.
    assert np.ma.getmaskarray(images[1].get_array())[1].all()
    assert [t.get_text() for t in fig.axes[1].get_xticklabels()] == channels


def test_fig7(rng):
    walk, jog = latent_walk(rng, 3), latent_walk(rng, 2)
    fig = pf.fig7(walk, jog, [(0, "both active"), (1, "jogging only"), (2, "neither")])
    assert len([a for a in fig.axes if a.get_visible()]) == 3
    assert_labelled(fig)


def test_fig8(stick):
    poses = walking_poses(stick)
    fig = pf.fig8(
        [("jogging", poses), ("walking", poses[::-1]), ("generated", poses)], stick, step=6
    )
    assert_labelled(fig)
    assert all(len(ax.lines) == 30 * 12 for ax in fig.axes)


def test_fig9(stick):
    poses = walking_poses(stick, 5)
    leg = stick.bones_of_channels(["rfemur.rx", "rtibia.rx"])
    arm = stick.bones_of_channels(["lhumerus.rx", "lradius.rx"])
    fig = pf.fig9(
        {"right leg": poses[0], "left arm": poses[0]},
        {"right leg": poses, "left arm": poses},
        {"right leg": leg, "left arm": arm},
        stick,
    )
    assert_labelled(fig)
    ax = fig.axes[0]
    red = [ln for ln in ax.lines if ln.get_color() == style.MISSING_COLOR]
    assert len(red) == 2 * len(leg)  # truth (dashed) + reconstruction (solid)
    assert {ln.get_linestyle() for ln in red} == {"--", "-"}


def test_fig10():
    t = np.arange(T)
    truth = np.stack([20 * np.sin(t / 10), 40 * (1 + np.sin(t / 7))], axis=-1)
    fig = pf.fig10(
        truth, truth + 2.0, 10, ["right hip pitch (rfemur.rx)", "right knee pitch (rtibia.rx)"]
    )
    assert_labelled(fig)
    demo, missing, filled = fig.axes[0].lines[:3]
    assert (
        len(demo.get_xdata()) == 10
        and missing.get_linestyle() == ":"
        and filled.get_xdata()[0] == 9
    )
    assert "(deg)" in fig.axes[0].get_ylabel()


def test_fig11(rng):
    demo = latent_walk(rng)
    rollouts = np.stack([demo + d * np.linspace(0, 1, T)[:, None] for d in (-0.2, 0.0, 0.2)])
    goals = rollouts[:, -1]
    fig = pf.fig11(demo, rollouts, goals, [0, 1])
    assert_labelled(fig)
    ax = fig.axes[0]
    assert sum(ln.get_linestyle() == "--" for ln in ax.lines) == 3
    grid = np.array([[a, b] for a in (-1, 0, 1) for b in (-1, 0, 1)])
    assert list(pf.goal_selection(grid, "cross")) == [1, 3, 4, 5, 7]
    assert list(pf.goal_selection(grid, "diagonal")) == [0, 4, 8]


# ---------------------------------------------------------------------------- byte stability


def test_save_twice_gives_identical_bytes(tmp_path, rng):
    lat = latent_walk(rng)
    outs = []
    for k in range(2):
        fig, _ = pf.fig5(
            {"aedmp": lat, "noninteg": lat}, {"aedmp": lat, "noninteg": lat}, dt=1 / 69
        )
        png, pdf = style.save_figure(fig, tmp_path / f"f{k}")
        outs.append((png.read_bytes(), pdf.read_bytes()))
    assert outs[0][0] == outs[1][0]
    assert outs[0][1] == outs[1][1]
    assert outs[0][0][:8] == b"\x89PNG\r\n\x1a\n" and outs[0][1][:5] == b"%PDF-"
    assert b"Software" not in outs[0][0] and b"CreationDate" not in outs[0][1]
    assert not list(tmp_path.glob(".*.tmp"))  # atomic writes leave no temporary file


def test_gif_is_valid_multiframe_and_byte_stable(tmp_path, stick):
    poses = walking_poses(stick, 6)
    tracks = [
        {"positions": poses, "label": "truth", "color": style.TRUTH_COLOR, "linestyle": "--"},
        {"positions": poses, "label": "reconstruction"},
    ]
    paths = [tmp_path / f"a{k}.gif" for k in range(2)]
    for path in paths:
        assert animate_tracks(path, stick, tracks, fps=10, dpi=40, title="test") == 6
    with Image.open(paths[0]) as im:
        assert im.format == "GIF"
        assert im.n_frames == 6
    assert paths[0].read_bytes() == paths[1].read_bytes()


def test_pick_unit_kinds():
    classes = ["both", "jogging_only", "neither", "both", "jogging_only"]
    act_w = np.array([0.5, 0.02, 0.01, 0.3, 0.05])
    act_j = np.array([0.6, 0.7, 0.03, 0.2, 0.3])
    kinds = pf.pick_unit_kinds(classes, act_w, act_j)
    assert [u for u, _ in kinds] == [0, 1, 2]
    assert "closest shown" not in " ".join(d for _, d in kinds)
    # A model without a "neither" unit: the closest one is shown, and the panel says so.
    kinds = pf.pick_unit_kinds(["both", "jogging_only", "both"], act_w[:3], act_j[:3])
    assert kinds[2][0] == 2 and "no inactive unit" in kinds[2][1]


# ---------------------------------------------------------------------------- rule bodies on fake experiment outputs


def _job(inputs, outputs, params):
    from types import SimpleNamespace

    return SimpleNamespace(
        input=SimpleNamespace(**inputs),
        output=SimpleNamespace(**outputs),
        params=dict(params),
        wildcards=SimpleNamespace(),
        threads=1,
        log=[],
    )


@pytest.fixture(scope="module")
def fake_outputs(tmp_path_factory, stick, mirror):
    """Small files with the keys of results/experiments/*.npz and a dataset, T = 12 frames."""
    import json

    from aedmp.data.preprocess import Dataset, save_dataset

    rng = np.random.default_rng(1)
    root = tmp_path_factory.mktemp("fake")
    n_t, all_ch = 12, stick.channels
    chans = [c for c in all_ch if not c.startswith("root.")][:50]
    cols = [all_ch.index(c) for c in chans]
    full = 0.2 * rng.standard_normal((3, n_t, len(all_ch)))
    status = root / "status.json"
    status.write_text(
        json.dumps({"status": "ok", "trial": "35_01", "asf": str(mirror / "subjects/35/35.asf")})
    )
    ds = Dataset(
        name="fake",
        sequences=full[..., cols] / 0.6,
        radians=full[..., cols],
        full_radians=full,
        sequence_trials=["35_01", "35_02", "35_03"],
        channels=chans,
        all_channels=list(all_ch),
        offset=np.zeros(50),
        scale=np.full(50, 0.6),
        meta={"dataset": "fake"},
    )
    save_dataset(ds, root / "data.npz", root / "data.json")
    lat = np.tanh(rng.standard_normal((4, n_t, 5)))
    np.savez(
        root / "generation.npz",
        latent_walking=lat[:2],
        latent_jogging=lat[2:],
        unit_classes=np.array(["both", "jogging_only", "neither", "both", "neither"]),
        activity_walking=np.array([0.5, 0.02, 0.01, 0.3, 0.05]),
        activity_jogging=np.array([0.6, 0.7, 0.03, 0.2, 0.04]),
        generating_unit=np.asarray(1),
        alphas=np.array([0.0, 0.5, 1.0]),
        generated_full_rad=full,
        walking_full_rad=full[:2],
        jogging_full_rad=full[1:],
        walking_truth_rad=full[:2, :, cols],
        source_truth_rad=full[1][:, cols],
        walking_trials=np.array(["35_01", "35_02"]),
        jogging_trials=np.array(["35_17", "35_18"]),
        all_channels=np.array(all_ch),
        channels=np.array(chans),
    )
    imp = {
        "channels": np.array(chans),
        "all_channels": np.array(all_ch),
        "figure_frames": np.array([3, 7]),
        "steps": np.arange(5),
    }
    for case, missing in (
        ("right_leg", ["rfemur.rx", "rfemur.ry", "rfemur.rz", "rtibia.rx"]),
        ("left_arm", ["lhumerus.rx", "lhumerus.ry", "lhumerus.rz", "lradius.rx"]),
    ):
        imp[f"{case}_steps_full_rad"] = 0.2 * rng.standard_normal((5, 2, len(all_ch)))
        imp[f"{case}_truth_full_rad"] = full[0, [3, 7]]
        imp[f"{case}_missing_channels"] = np.array(missing)
    np.savez(root / "imputation_steps.npz", **imp)
    np.savez(
        root / "missing_section.npz",
        truth_rad=full[:, :, cols],
        filled_rad=full[:, :, cols] + 0.01,
        n_observed=np.asarray(4),
        channels=np.array(chans),
        test_trials=np.array(["35_02"] * 3),
    )
    grid = np.array([[-0.2, -0.2], [0.0, 0.0], [0.2, 0.2]])
    np.savez(
        root / "goal_change.npz",
        units=np.array([0, 2]),
        offset_grid=grid,
        goals=lat[0, -1] + np.pad(grid, ((0, 0), (0, 3))),
        rollouts=lat[:3],
        demo_latent=lat[0],
        joint_rad=full[:, :, cols],
        truth_rad=full[0][:, cols],
    )
    np.savez(
        root / "predictions.npz", truth_rad=full[:1, :, cols], prediction_rad=full[1:2, :, cols]
    )
    return root


def run_figure_step(monkeypatch, name, inputs, params, out_dir):
    """Run a figure step and return the figure it saved (the step's own drawing code, with
    ``_save`` recording the figure beside writing it)."""
    from aedmp.steps import figures as steps

    drawn = []
    real_save = steps._save

    def recording_save(job, fig, dpi):
        drawn.append(fig)
        real_save(job, fig, dpi)

    monkeypatch.setattr(steps, "_save", recording_save)
    out = {"png": str(out_dir / f"{name}.png"), "pdf": str(out_dir / f"{name}.pdf")}
    getattr(steps, name)(_job(inputs, out, {**params, "dpi": 50}))
    assert len(drawn) == 1
    with Image.open(out["png"]) as im:
        assert im.format == "PNG"
    return drawn[0]


FIG_PARAMS = {
    "fig7": {"active_threshold": 0.1},
    "fig8": {"frame_step": 6, "include_alpha0": False, "view": "side"},
    "fig9": {"cases": ["right_leg", "left_arm"], "view": "oblique"},
    "fig10": {
        "channels": ["rfemur.rx", "rtibia.rx"],
        "labels": ["right hip pitch", "right knee pitch"],
        "sequence": 0,
    },
    "fig11": {"goals_shown": "cross"},
}


def fig10_lines(fig):
    """Per panel: (demonstration, truth of the missing section, fill) lines by style."""
    out = []
    for ax in [a for a in fig.axes if a.lines]:
        red = [ln for ln in ax.lines if ln.get_color() == style.TRUTH_COLOR]
        blue = [ln for ln in ax.lines if ln.get_color() == style.PREDICTION_COLOR]
        (demo,) = [ln for ln in red if ln.get_linestyle() == "-"]
        (missing,) = [ln for ln in red if ln.get_linestyle() == ":"]
        (fill,) = blue
        out.append((demo, missing, fill))
    return out


def check_fig10(fig, z, params):
    """Fig 10 plots, per channel, the observed truth (solid red), the missing truth (dotted
    red) and the fill (blue) of the configured sequence, in degrees; the fill is not the truth."""
    channels = [str(c) for c in z["channels"]]
    s, n = int(params["sequence"]), int(z["n_observed"])
    panels = fig10_lines(fig)
    assert len(panels) == len(params["channels"])
    for (demo, missing, fill), c in zip(panels, params["channels"]):
        j = channels.index(c)
        truth = np.rad2deg(z["truth_rad"][s][:, j])
        filled = np.rad2deg(z["filled_rad"][s][:, j])
        np.testing.assert_allclose(demo.get_xydata(), np.c_[np.arange(n), truth[:n]])
        np.testing.assert_allclose(missing.get_ydata(), truth[n - 1 :])
        np.testing.assert_allclose(fill.get_xdata(), np.arange(n - 1, len(truth)))
        np.testing.assert_allclose(fill.get_ydata(), filled[n - 1 :])
        assert not np.allclose(fill.get_ydata()[1:], truth[n:]), "Fig 10 draws the truth as fill"


def check_fig11(fig, z, params):
    """Fig 11 plots the rollouts and the demonstration in the plane of the npz's two units."""
    units = [int(u) for u in z["units"]]
    shown = pf.goal_selection(z["offset_grid"], params["goals_shown"])
    ax = fig.axes[0]
    dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    assert len(dashed) == len(shown)
    for ln, g in zip(dashed, shown):
        np.testing.assert_allclose(ln.get_xydata(), z["rollouts"][g][:, units])
    demo = [ln for ln in ax.lines if ln.get_label() == "demonstration"]
    np.testing.assert_allclose(demo[0].get_xydata(), z["demo_latent"][:, units])


def check_fig7(fig, z, params):
    """Fig 7: one panel per unit kind, each unit's walking (red) and jogging (blue) latents."""
    kinds = pf.pick_unit_kinds(
        [str(c) for c in z["unit_classes"]], z["activity_walking"], z["activity_jogging"]
    )
    axes = [a for a in fig.axes if a.get_visible() and a.lines]
    assert len(axes) == len(kinds) == 3
    for ax, (unit, _) in zip(axes, kinds):
        red = [ln for ln in ax.lines if ln.get_color() == style.TRUTH_COLOR]
        blue = [ln for ln in ax.lines if ln.get_color() == style.PREDICTION_COLOR]
        np.testing.assert_allclose([ln.get_ydata() for ln in red], z["latent_walking"][..., unit])
        np.testing.assert_allclose([ln.get_ydata() for ln in blue], z["latent_jogging"][..., unit])
        assert f"unit {unit + 1}" in ax.get_title()


CHECKS = {"fig7": check_fig7, "fig10": check_fig10, "fig11": check_fig11}


def fake_inputs(r, name):
    return {
        "fig7": {"generation": r / "generation.npz"},
        "fig8": {"generation": r / "generation.npz", "status": r / "status.json"},
        "fig9": {"imputation": r / "imputation_steps.npz", "status": r / "status.json"},
        "fig10": {"missing_section": r / "missing_section.npz"},
        "fig11": {"goal_change": r / "goal_change.npz"},
    }[name]


@pytest.mark.parametrize("name", ["fig7", "fig10", "fig11"])
def test_figure_steps_plot_their_inputs_data(fake_outputs, name, monkeypatch):
    inputs = fake_inputs(fake_outputs, name)
    fig = run_figure_step(monkeypatch, name, inputs, FIG_PARAMS[name], fake_outputs)
    assert_labelled(fig)
    CHECKS[name](fig, _npz_dict(next(iter(inputs.values()))), FIG_PARAMS[name])


def test_fig9_step_draws_truth_and_reconstruction_of_the_missing_limb(fake_outputs, monkeypatch):
    inputs = fake_inputs(fake_outputs, "fig9")
    fig = run_figure_step(monkeypatch, "fig9", inputs, FIG_PARAMS["fig9"], fake_outputs)
    assert_labelled(fig)
    z = _npz_dict(inputs["imputation"])
    red = [ln for ax in fig.axes for ln in ax.lines if ln.get_color() == style.MISSING_COLOR]
    assert {ln.get_linestyle() for ln in red} == {"--", "-"}
    # the reconstruction differs from the truth, so the two red line sets differ
    dashed = np.concatenate([ln.get_xydata() for ln in red if ln.get_linestyle() == "--"])
    solid = np.concatenate([ln.get_xydata() for ln in red if ln.get_linestyle() == "-"])
    assert dashed.shape == solid.shape and not np.allclose(dashed, solid)
    assert z["right_leg_steps_full_rad"].shape[0] == 5


def test_fig8_step_draws_every_sequence_as_a_filmstrip(fake_outputs, monkeypatch):
    inputs = fake_inputs(fake_outputs, "fig8")
    fig = run_figure_step(monkeypatch, "fig8", inputs, FIG_PARAMS["fig8"], fake_outputs)
    assert_labelled(fig)
    strips = [ax for ax in fig.axes if ax.lines]
    # jogging, walking, the generated steps alpha > 0 (include_alpha0: false)
    assert [ax.get_title(loc="left").split(" (")[0] for ax in strips[:2]] == ["jogging", "walking"]
    assert len(strips) == 2 + 2
    assert all(len(ax.lines) == 30 * 2 for ax in strips)  # 12 frames every 6: 2 poses of 30 bones


def test_fig10_step_fails_if_it_plots_the_truth_as_the_fill(fake_outputs, monkeypatch, tmp_path):
    # The check above is not vacuous: on a file whose fill is the truth it fails.
    z = _npz_dict(fake_outputs / "missing_section.npz")
    z["filled_rad"] = z["truth_rad"].copy()
    np.savez(tmp_path / "ms.npz", **z)
    fig = run_figure_step(
        monkeypatch,
        "fig10",
        {"missing_section": tmp_path / "ms.npz"},
        FIG_PARAMS["fig10"],
        tmp_path,
    )
    with pytest.raises(AssertionError, match="draws the truth"):
        check_fig10(fig, z, FIG_PARAMS["fig10"])


def _npz_dict(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize(
    "name", ["anim_walk_reconstruction", "anim_slow_jog", "anim_punch_goal_shift"]
)
def test_animation_steps_on_fake_outputs(fake_outputs, name):
    from aedmp.steps import figures as steps

    r = fake_outputs
    inputs = {
        "anim_walk_reconstruction": {"data": r / "data.npz", "predictions": r / "predictions.npz"},
        "anim_slow_jog": {"generation": r / "generation.npz"},
        "anim_punch_goal_shift": {"data": r / "data.npz", "goal_change": r / "goal_change.npz"},
    }[name]
    out = {"gif": str(r / f"{name}.gif")}
    params = {"fps": 10, "dpi": 30, "view": "side", "seed": 0, "eval_trial": "35_01"}
    getattr(steps, name)(_job({**inputs, "status": r / "status.json"}, out, params))
    with Image.open(out["gif"]) as im:
        assert im.format == "GIF" and im.n_frames == 12

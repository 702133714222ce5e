"""Forward kinematics: convention, invariants on real trials, hand-computed poses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aedmp.data.amc import channel_layout, parse_amc
from aedmp.data.asf import parse_asf
from aedmp.data.skeleton import (
    axis_rotation,
    embed_channels,
    euler_matrix,
    forward_kinematics,
    joint_names,
    rest_pose,
    segments,
)


@pytest.fixture(scope="module")
def skeleton35(mirror: Path):
    return parse_asf(mirror / "subjects/35/35.asf")


@pytest.fixture(scope="module")
def walk(mirror: Path, skeleton35):
    return parse_amc(mirror / "subjects/35/35_01.amc", skeleton35)


@pytest.fixture(scope="module")
def cartwheel(mirror: Path):
    skeleton = parse_asf(mirror / "subjects/49/49.asf")
    return skeleton, parse_amc(mirror / "subjects/49/49_06.amc", skeleton)


def _pose(skeleton, **degrees: float) -> np.ndarray:
    """One frame (radians for angles) with the given channels set, e.g. lfemur_rx=90."""
    channels = channel_layout(skeleton)
    values = [np.deg2rad(v) if not k.startswith("root_t") else v for k, v in degrees.items()]
    return embed_channels(np.array(values), [k.replace("_", ".") for k in degrees], channels)


def _reference_fk(skeleton, channels, frame_rad) -> dict[str, np.ndarray]:
    """Independent per-frame, recursive FK with scipy rotations (extrinsic Euler angles).

    scipy's lowercase sequences are extrinsic, so "xyz" applies X first: Rz·Ry·Rx, the
    Acclaim composition for column vectors. ``a * b`` applies b first.
    """
    value = dict(zip(channels, frame_rad))
    deg = skeleton.angle_unit == "deg"
    root = skeleton.root

    def frame_of(angles_xyz, order):
        return Rotation.from_euler(
            order.lower(), [angles_xyz["XYZ".index(c)] for c in order], degrees=deg
        )

    root_c = frame_of(root.orientation, root.axis_order)
    sequence = "".join(c[1].lower() for c in root.order if c.startswith("R"))
    root_m = Rotation.from_euler(sequence, [value[f"root.r{a}"] for a in sequence])
    rotation = {"root": root_c * root_m * root_c.inv()}
    position = {
        "root": root.position + np.array([value["root.tx"], value["root.ty"], value["root.tz"]])
    }

    def visit(parent: str) -> None:
        for name in skeleton.children[parent]:
            bone = skeleton.bones[name]
            c = frame_of(bone.axis, bone.axis_order)
            if bone.dof:
                seq = "".join(d[1] for d in bone.dof)
                m = Rotation.from_euler(seq, [value[f"{name}.{d}"] for d in bone.dof])
            else:
                m = Rotation.identity()
            rotation[name] = rotation[parent] * c * m * c.inv()
            position[name] = position[parent] + rotation[name].apply(bone.length * bone.direction)
            visit(name)

    visit("root")
    return position


def test_euler_matrix_composes_first_letter_first() -> None:
    angles = np.array([0.3, -0.7, 1.1])
    rx, ry, rz = (axis_rotation(a, t) for a, t in zip("xyz", angles))
    np.testing.assert_allclose(euler_matrix(angles, "XYZ"), rz @ ry @ rx, atol=1e-15)
    np.testing.assert_allclose(euler_matrix(angles, "ZYX"), rx @ ry @ rz, atol=1e-15)
    np.testing.assert_allclose(
        euler_matrix(angles, "XYZ"), Rotation.from_euler("xyz", angles).as_matrix(), atol=1e-15
    )
    # Right-handed: +90° about z takes x to y.
    np.testing.assert_allclose(axis_rotation("z", np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_matches_independent_reference(walk, skeleton35, cartwheel) -> None:
    for skeleton, motion in ((skeleton35, walk), cartwheel):
        radians = motion.radians()
        positions = forward_kinematics(skeleton, motion.channels, radians)
        names = joint_names(skeleton)
        for t in (0, motion.n_frames // 2, motion.n_frames - 1):
            reference = _reference_fk(skeleton, motion.channels, radians[t])
            expected = np.array([reference[name] for name in names])
            np.testing.assert_allclose(positions[t], expected, atol=1e-9)


@pytest.mark.parametrize("which", ["walk", "cartwheel"])
def test_bone_lengths_preserved_in_every_frame(which: str, walk, skeleton35, cartwheel) -> None:
    skeleton, motion = (skeleton35, walk) if which == "walk" else cartwheel
    positions = forward_kinematics(skeleton, motion.channels, motion.radians())
    assert positions.shape == (motion.n_frames, 31, 3)
    for parent_index, child_index in segments(skeleton):
        bone = skeleton.bones[joint_names(skeleton)[child_index]]
        distance = np.linalg.norm(positions[:, child_index] - positions[:, parent_index], axis=-1)
        np.testing.assert_allclose(
            distance, bone.length * np.linalg.norm(bone.direction), rtol=1e-12
        )
    # The root follows the AMC translation.
    np.testing.assert_array_equal(positions[:, 0], motion.frames[:, :3])


@pytest.mark.parametrize("subject", ["35", "143"])
def test_zero_pose_is_the_asf_rest_pose(mirror: Path, subject: str) -> None:
    skeleton = parse_asf(mirror / f"subjects/{subject}/{subject}.asf")
    pose = rest_pose(skeleton)
    names = joint_names(skeleton)
    for index, name in enumerate(names[1:], start=1):
        expected = np.zeros(3)
        node = name
        while node != "root":  # sum of direction·length along the chain to root
            expected += skeleton.bones[node].length * skeleton.bones[node].direction
            node = skeleton.parent[node]
        np.testing.assert_allclose(pose[index], expected, atol=1e-12)
    np.testing.assert_array_equal(pose[0], [0, 0, 0])


def test_lowerback_rx_90_tips_the_upper_body_forward(skeleton35) -> None:
    # lowerback's axis is 0 0 0, so its rx is about world x: (x, y, z) -> (x, -z, y)
    # for everything from lowerback down, pivoting about the root.
    rest = rest_pose(skeleton35)
    bent = forward_kinematics(
        skeleton35, channel_layout(skeleton35), _pose(skeleton35, lowerback_rx=90)
    )
    names = joint_names(skeleton35)
    lowerback = skeleton35.bones["lowerback"]
    dx, dy, dz = lowerback.length * lowerback.direction
    np.testing.assert_allclose(bent[names.index("lowerback")], [dx, -dz, dy], atol=1e-12)
    upper_body = {"lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head"}
    upper_body |= {
        n
        for n in names
        if n[1:] in ("clavicle", "humerus", "radius", "wrist", "hand", "fingers", "thumb")
    }
    for index, name in enumerate(names):
        x, y, z = rest[index]
        expected = [x, -z, y] if name in upper_body else [x, y, z]
        np.testing.assert_allclose(bent[index], expected, atol=1e-12)
    # The head, straight up at rest, now points forward (+z: the direction the toes point).
    assert bent[names.index("head"), 2] > 10 and abs(bent[names.index("head"), 1]) < 1.5


@pytest.mark.parametrize(("angle", "sign"), [(90.0, -1.0), (-90.0, 1.0)])
def test_lfemur_rx_rotates_the_leg_about_the_bones_own_x_axis(
    skeleton35, angle: float, sign: float
) -> None:
    # lfemur: axis 0 0 20 XYZ, so its local x axis is a = Rz(20°)·x = (cos20°, sin20°, 0).
    # Femur and tibia point along d = (sin20°, -cos20°, 0) ⟂ a; a ±90° turn about a gives
    # ±a×d = ∓(0, 0, 1): +rx swings the leg backwards (hip extension, limit +20°),
    # -rx forwards (flexion, limit -160°). Hand-computed, not taken from the code.
    names = joint_names(skeleton35)
    posed = forward_kinematics(
        skeleton35, channel_layout(skeleton35), _pose(skeleton35, lfemur_rx=angle)
    )
    rest = rest_pose(skeleton35)
    hip = rest[names.index("lhipjoint")]
    femur, tibia = skeleton35.bones["lfemur"], skeleton35.bones["ltibia"]
    a = np.array([np.cos(np.deg2rad(20)), np.sin(np.deg2rad(20)), 0.0])

    def rotated(v):  # Rodrigues, |angle| = 90°
        return np.sign(angle) * np.cross(a, v) + a * (a @ v)

    knee = hip + femur.length * rotated(femur.direction)
    ankle = knee + tibia.length * rotated(tibia.direction)
    np.testing.assert_allclose(posed[names.index("lfemur")], knee, atol=1e-12)
    np.testing.assert_allclose(posed[names.index("ltibia")], ankle, atol=1e-12)
    np.testing.assert_allclose(knee - hip, [0, 0, sign * femur.length], atol=1e-5)
    # The other leg and the upper body stay at rest.
    for name in ("rfemur", "rtoes", "head", "lhand"):
        np.testing.assert_allclose(posed[names.index(name)], rest[names.index(name)], atol=1e-12)


def test_root_translation_and_rotation(skeleton35) -> None:
    rest = rest_pose(skeleton35)
    channels = channel_layout(skeleton35)
    moved = forward_kinematics(
        skeleton35, channels, _pose(skeleton35, root_tx=1.0, root_ty=2.0, root_tz=-3.0)
    )
    np.testing.assert_allclose(moved, rest + [1.0, 2.0, -3.0], atol=1e-12)
    turned = forward_kinematics(skeleton35, channels, _pose(skeleton35, root_ry=90, root_tx=5.0))
    x, y, z = rest.T  # Ry(90°): (x, y, z) -> (z, y, -x), then the translation
    np.testing.assert_allclose(turned, np.stack([z + 5.0, y, -x], axis=-1), atol=1e-12)


def test_walking_keeps_the_feet_on_a_floor(walk, skeleton35) -> None:
    # Convention check against physics: in a walk the lowest foot point touches the same
    # floor in every frame. Measured on 35_01: std 0.16 units with this convention, 0.42
    # with C and C⁻¹ swapped (L = Cᵀ M C), 0.26 with the dof order reversed (Rx Ry Rz).
    positions = forward_kinematics(skeleton35, walk.channels, walk.radians())
    names = joint_names(skeleton35)
    feet = [names.index(n) for n in ("lfoot", "ltoes", "rfoot", "rtoes")]
    lowest = positions[:, feet, 1].min(axis=1)
    assert lowest.std() < 0.2
    head, root = positions[:, names.index("head"), 1], positions[:, 0, 1]
    assert (head > root + 8).all() and (root > lowest + 12).all()
    # Walking forward along +z while facing +z (toes ahead of heels).
    assert positions[-1, 0, 2] - positions[0, 0, 2] > 50
    toes_ahead = positions[:, names.index("ltoes"), 2] > positions[:, names.index("ltibia"), 2]
    assert toes_ahead.mean() > 0.95


def test_segments_and_joint_names(skeleton35) -> None:
    names = joint_names(skeleton35)
    assert names[0] == "root" and names[1:] == list(skeleton35.bones) and len(names) == 31
    pairs = segments(skeleton35)
    assert len(pairs) == 30 and len({child for _, child in pairs}) == 30
    for parent_index, child_index in pairs:
        assert skeleton35.parent[names[child_index]] == names[parent_index]
    assert (0, names.index("lowerback")) in pairs and (
        names.index("lwrist"),
        names.index("lthumb"),
    ) in pairs


def test_batched_shapes_and_channel_order(walk, skeleton35) -> None:
    radians = walk.radians()[:6]
    flat = forward_kinematics(skeleton35, walk.channels, radians)
    batched = forward_kinematics(skeleton35, walk.channels, radians.reshape(2, 3, -1))
    np.testing.assert_array_equal(batched.reshape(6, 31, 3), flat)
    np.testing.assert_array_equal(
        forward_kinematics(skeleton35, walk.channels, radians[4]), flat[4]
    )
    permutation = np.random.default_rng(0).permutation(len(walk.channels))
    shuffled = forward_kinematics(
        skeleton35, [walk.channels[i] for i in permutation], radians[:, permutation]
    )
    np.testing.assert_allclose(shuffled, flat, atol=1e-12)
    with pytest.raises(ValueError, match="missing"):
        forward_kinematics(skeleton35, walk.channels[:-1], radians[:, :-1])
    with pytest.raises(ValueError):
        forward_kinematics(skeleton35, walk.channels, radians[:, :-1])


def test_embed_channels_puts_zeros_elsewhere(skeleton35) -> None:
    channels = channel_layout(skeleton35)
    values = np.array([[1.0, 2.0], [3.0, 4.0]])
    full = embed_channels(values, ["lfemur.rz", "root.ty"], channels)
    assert full.shape == (2, 62)
    assert full[1, channels.index("lfemur.rz")] == 3.0 and full[0, channels.index("root.ty")] == 2.0
    assert np.count_nonzero(full) == 4
    with pytest.raises(ValueError):
        embed_channels(values, ["lfemur.rz", "lhipjoint.rx"], channels)

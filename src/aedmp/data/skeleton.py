"""Forward kinematics for Acclaim (ASF/AMC) skeletons, batched over frames.

Convention
----------
Column vectors, ``v_world = R @ v``; rotations are right-handed, angles in radians.

``euler(angles, order)``
    ``angles = (ax, ay, az)`` are rotations about X, Y, Z; ``order`` says which is
    applied first. ``order="XYZ"`` gives ``Rz(az) @ Ry(ay) @ Rx(ax)`` (X first).
``C_b``
    ``euler(bone.axis, bone.axis_order)``: the bone's local frame in world coordinates.
``M_b``
    The frame's dof rotations of bone b composed in ``dof`` order, first dof applied
    first: ``dof rx ry rz`` gives ``Rz(rz) @ Ry(ry) @ Rx(rx)``. A missing dof is 0.
``L_b = C_b @ M_b @ C_b.T``
    The local motion: ``M_b`` expressed about the bone's own axes.
``G_b = G_parent @ L_b``
    Global rotation. Root: ``G_root = C_root @ M_root @ C_root.T`` with ``C_root`` from
    ``:root orientation``/``axis`` and ``M_root`` from the RX/RY/RZ channels in
    ``:root order``.
``p_b = p_parent + G_b @ (length_b * direction_b)``
    End point of bone b; ``p_root = position + (tx, ty, tz)``.

This is the Acclaim specification's ``L = C⁻¹ M C`` written for column vectors (the
specification multiplies row vectors, ``v' = v C⁻¹ M C``, and composes ``C = Cx Cy Cz``
for ``XYZ``; transposing both gives the formulas above). It is also the convention of
the widely used ``amc_parser.py`` reader (``parent.matrix · C · euler2mat(rx, ry, rz) ·
C⁻¹`` with transforms3d's static-xyz ``euler2mat = Rz Ry Rx``). In CMU data it makes
positive ``lfemur.rx`` swing the leg backwards (hip extension, limit +20°) and keeps the
feet on a common floor while walking; tests/test_skeleton.py checks both.

Joints are ``root`` followed by every bone's end point, in ASF file order
(:func:`joint_names`); positions are in ASF length units.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .amc import bone_channel_names, channel_layout
from .asf import ROOT, Skeleton


def axis_rotation(axis: str, angle: np.ndarray | float) -> np.ndarray:
    """Right-handed rotation matrices about ``axis`` ('x', 'y' or 'z').

    ``angle``: shape (...), radians. Returns shape (..., 3, 3).
    """
    angle = np.asarray(angle, dtype=np.float64)
    cos, sin = np.cos(angle), np.sin(angle)
    one, zero = np.ones_like(angle), np.zeros_like(angle)
    matrices = {
        "x": ((one, zero, zero), (zero, cos, -sin), (zero, sin, cos)),
        "y": ((cos, zero, sin), (zero, one, zero), (-sin, zero, cos)),
        "z": ((cos, -sin, zero), (sin, cos, zero), (zero, zero, one)),
    }
    rows = matrices.get(axis.lower())
    if rows is None:
        raise ValueError(f"axis must be x, y or z, not {axis!r}")
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def euler_matrix(angles: Sequence[float] | np.ndarray, order: str) -> np.ndarray:
    """Rotation for Euler angles about X, Y, Z applied in ``order`` (first letter first).

    ``angles``: shape (..., 3) radians, indexed by axis (x, y, z), not by position in
    ``order``. Returns shape (..., 3, 3); ``"XYZ"`` gives ``Rz @ Ry @ Rx``.
    """
    angles = np.asarray(angles, dtype=np.float64)
    return _dof_rotation(angles, [(letter, "XYZ".index(letter)) for letter in order.upper()])


def joint_names(skeleton: Skeleton) -> list[str]:
    """``["root", *bones in ASF file order]``: the joint axis of :func:`forward_kinematics`."""
    return [ROOT, *skeleton.bones]


def segments(skeleton: Skeleton) -> list[tuple[int, int]]:
    """(parent_index, child_index) pairs into :func:`joint_names`, one per bone.

    Each pair is the bone itself: from its parent's end point to its own end point.
    """
    index = {name: position for position, name in enumerate(joint_names(skeleton))}
    return [(index[skeleton.parent[name]], index[name]) for name in skeleton.bones]


def embed_channels(
    values: np.ndarray, subset: Sequence[str], channels: Sequence[str]
) -> np.ndarray:
    """Place ``values`` (shape (..., K), columns named by ``subset``) into a zero array of
    shape (..., C) with columns ``channels``; every name in ``subset`` must be in ``channels``.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.shape[-1] != len(subset):
        raise ValueError(f"values have {values.shape[-1]} columns but {len(subset)} channel names")
    column = {name: position for position, name in enumerate(channels)}
    unknown = [name for name in subset if name not in column]
    if unknown:
        raise ValueError(f"channels not in the layout: {unknown}")
    out = np.zeros(values.shape[:-1] + (len(channels),), dtype=np.float64)
    out[..., [column[name] for name in subset]] = values
    return out


def _skeleton_angles(skeleton: Skeleton, angles: np.ndarray) -> np.ndarray:
    """ASF constants (bone axis, root orientation) are in the ASF's angle unit."""
    return (
        np.deg2rad(angles) if skeleton.angle_unit == "deg" else np.asarray(angles, dtype=np.float64)
    )


def _dof_rotation(frames: np.ndarray, dofs: Sequence[tuple[str, int]]) -> np.ndarray:
    """Compose per-frame rotations for ``(axis letter, column)`` dofs, first applied first
    (for Euler angles, the columns are the angles' axes).

    ``frames``: (..., C) radians. Returns (..., 3, 3).
    """
    result = np.broadcast_to(np.eye(3), frames.shape[:-1] + (3, 3))
    for axis, column in dofs:
        result = axis_rotation(axis, frames[..., column]) @ result
    return result


def forward_kinematics(
    skeleton: Skeleton, channels: Sequence[str], frames_rad: np.ndarray
) -> np.ndarray:
    """Joint positions for each frame.

    ``channels``: the C channel names of ``frames_rad``'s columns; must be exactly the
    skeleton's channels (see :func:`aedmp.data.amc.channel_layout`), in any order.
    ``frames_rad``: shape (..., C); root translations in ASF length units, all other
    channels in radians (e.g. :meth:`aedmp.data.amc.Motion.radians`).
    Returns shape (..., J, 3) in ASF length units, joints as in :func:`joint_names`.
    """
    frames = np.asarray(frames_rad, dtype=np.float64)
    channels = tuple(channels)
    if frames.shape[-1:] != (len(channels),):
        raise ValueError(f"frames of shape {frames.shape} do not have {len(channels)} columns")
    expected = set(channel_layout(skeleton))
    if len(set(channels)) != len(channels) or set(channels) != expected:
        missing = sorted(expected - set(channels))
        unknown = sorted(set(channels) - expected)
        raise ValueError(
            f"channels must be the skeleton's channels once each; missing {missing}, unknown {unknown}"
        )
    column = {name: position for position, name in enumerate(channels)}
    names = joint_names(skeleton)
    joint_index = {name: position for position, name in enumerate(names)}
    lead = frames.shape[:-1]
    positions = np.empty(lead + (len(names), 3), dtype=np.float64)

    root = skeleton.root
    root_channels = bone_channel_names(skeleton, ROOT)  # "root.tx", ... in root.order
    translation = np.stack([frames[..., column[f"{ROOT}.t{axis}"]] for axis in "xyz"], axis=-1)
    positions[..., 0, :] = root.position + translation
    root_rotations = [
        (name[-1], column[name]) for name in root_channels if name.startswith(f"{ROOT}.r")
    ]
    root_frame = euler_matrix(_skeleton_angles(skeleton, root.orientation), root.axis_order)
    rotation = {ROOT: root_frame @ _dof_rotation(frames, root_rotations) @ root_frame.T}

    for name in skeleton.topological_order():
        bone = skeleton.bones[name]
        parent = skeleton.parent[name]
        local_frame = euler_matrix(_skeleton_angles(skeleton, bone.axis), bone.axis_order)
        dofs = [(dof[-1], column[f"{name}.{dof}".lower()]) for dof in bone.dof]
        local = local_frame @ _dof_rotation(frames, dofs) @ local_frame.T
        rotation[name] = rotation[parent] @ local
        offset = rotation[name] @ (bone.length * bone.direction)  # (..., 3)
        positions[..., joint_index[name], :] = positions[..., joint_index[parent], :] + offset
    return positions


def rest_pose(skeleton: Skeleton) -> np.ndarray:
    """Joint positions, shape (J, 3), with every channel zero (ASF length units)."""
    channels = channel_layout(skeleton)
    return forward_kinematics(skeleton, channels, np.zeros(len(channels)))

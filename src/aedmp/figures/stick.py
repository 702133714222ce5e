"""Stick figures of CMU skeletons: joint angles -> forward kinematics -> 2-D drawing.

Geometry
--------
Positions come from :func:`aedmp.data.skeleton.forward_kinematics` in ASF length units;
with CMU's ``:units length 0.45`` one unit is 1/0.45 inch, so :func:`length_to_metres`
gives ``0.0254 / 0.45``. The root's six channels are always set to zero here: the
pelvis sits at the origin, the body faces +z, its left side is +x and y points up (the
rest pose of CMU's skeletons).

Projection
----------
:data:`VIEWS` maps a view name to the world axes that become the drawing's horizontal
and vertical axes. ``"side"`` (the default) looks at the body's right side: horizontal =
z (the walking direction, to the right), vertical = y (up). ``"front"``: the viewer
faces the subject, horizontal = x (the subject's left on the viewer's right), vertical
= y. ``"oblique"`` turns the side view 30° about y so that left and right limbs
separate. A figure uses one view for all its panels (its rule's ``view`` parameter).

In the side view left and right limbs overlap, so the near (right) limbs are drawn dark
and the far (left) limbs light grey (:data:`RIGHT_SHADE`, :data:`LEFT_SHADE`) unless a
colour is forced.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from aedmp.data.amc import channel_layout
from aedmp.data.asf import Skeleton, parse_asf
from aedmp.data.skeleton import embed_channels, forward_kinematics, joint_names, segments

INCH_M = 0.0254
#: Unit vectors (world coordinates) of the drawing's horizontal and vertical directions.
VIEWS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "side": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    "front": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "oblique": ((np.sin(np.deg2rad(30.0)), 0.0, np.cos(np.deg2rad(30.0))), (0.0, 1.0, 0.0)),
}
DEFAULT_VIEW = "side"
#: How a view reads in a caption (the subject faces +z, its right side towards the viewer).
VIEW_DESCRIPTIONS = {
    "side": "side view, facing right",
    "front": "front view",
    "oblique": "oblique view, turned 30°",
}
LEFT_SHADE = "0.6"
RIGHT_SHADE = "0.05"
CENTRE_SHADE = "0.25"


def project(positions: np.ndarray, view: str = DEFAULT_VIEW) -> np.ndarray:
    """(..., 3) world positions -> (..., 2) drawing coordinates (horizontal, vertical)."""
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; choose from {sorted(VIEWS)}")
    horizontal, vertical = (np.asarray(v, dtype=np.float64) for v in VIEWS[view])
    positions = np.asarray(positions, dtype=np.float64)
    return np.stack([positions @ horizontal, positions @ vertical], axis=-1)


def length_to_metres(skeleton: Skeleton) -> float:
    """Metres per ASF length unit (CMU: ``length 0.45`` -> 1/0.45 inch)."""
    return INCH_M / float(skeleton.units.get("length", 1.0))


def bone_side(name: str, bones: Iterable[str]) -> str:
    """``"left"``, ``"right"`` or ``"centre"`` for a CMU bone name (lfemur, rtibia, head...)."""
    bones = set(bones)
    if name[:1] == "l" and "r" + name[1:] in bones:
        return "left"
    if name[:1] == "r" and "l" + name[1:] in bones:
        return "right"
    return "centre"


@dataclass
class StickModel:
    """A skeleton prepared for drawing: bone segments, sides, channel layout, unit scale.

    ``base`` (62,) fills every channel that a drawn frame does not set (the channels the
    dataset dropped for low variance); the root's channels are always zeroed.
    """

    skeleton: Skeleton
    base: np.ndarray | None = None
    joints: list[str] = field(init=False)
    bones: list[str] = field(init=False)
    segments: list[tuple[int, int]] = field(init=False)
    channels: list[str] = field(init=False)
    sides: list[str] = field(init=False)
    metres_per_unit: float = field(init=False)

    def __post_init__(self) -> None:
        self.joints = joint_names(self.skeleton)
        self.bones = list(self.skeleton.bones)
        self.segments = segments(self.skeleton)
        self.channels = list(channel_layout(self.skeleton))
        self.sides = [bone_side(b, self.bones) for b in self.bones]
        self.metres_per_unit = length_to_metres(self.skeleton)
        if self.base is not None:
            self.base = np.asarray(self.base, dtype=np.float64)
            if self.base.shape != (len(self.channels),):
                raise ValueError(
                    f"base frame has shape {self.base.shape}, expected ({len(self.channels)},)"
                )

    @classmethod
    def from_asf(
        cls, path, base: np.ndarray | None = None, base_channels: Sequence[str] | None = None
    ) -> StickModel:
        """Parse an ASF; ``base`` may be given in ``base_channels`` order (e.g. a dataset's
        ``all_channels``) and is reordered to the skeleton's layout."""
        skeleton = parse_asf(path)
        if base is not None and base_channels is not None:
            base = embed_channels(
                np.asarray(base), list(base_channels), list(channel_layout(skeleton))
            )
        return cls(skeleton, base)

    def full_frames(self, values_rad: np.ndarray, subset: Sequence[str]) -> np.ndarray:
        """(..., K) radians named by ``subset`` -> (..., 62) frames in the skeleton's layout,
        other channels from ``base`` (or 0), root channels 0."""
        values_rad = np.asarray(values_rad, dtype=np.float64)
        frames = embed_channels(values_rad, list(subset), self.channels)
        if self.base is not None:
            unset = np.array([c not in set(subset) for c in self.channels])
            frames[..., unset] = self.base[unset]
        root = np.array([c.startswith("root.") for c in self.channels])
        frames[..., root] = 0.0
        return frames

    def positions(self, values_rad: np.ndarray, subset: Sequence[str]) -> np.ndarray:
        """Joint positions (..., J, 3) in metres of frames given on ``subset`` channels (radians)."""
        pos = forward_kinematics(self.skeleton, self.channels, self.full_frames(values_rad, subset))
        return pos * self.metres_per_unit

    def rest_positions(self) -> np.ndarray:
        """Joint positions (J, 3) in metres of the rest pose (every angle 0)."""
        return self.positions(np.zeros((0,)), [])

    def bones_of_channels(self, channels: Iterable[str]) -> list[int]:
        """Segment indices of the bones that own ``channels`` ("rfemur.rx" -> rfemur) and of
        every bone below them (the limb those angles move)."""
        chosen = {c.split(".")[0] for c in channels}
        changed = True
        while changed:
            changed = False
            for bone in self.bones:
                if bone not in chosen and self.skeleton.parent[bone] in chosen:
                    chosen.add(bone)
                    changed = True
        return [k for k, bone in enumerate(self.bones) if bone in chosen]

    def segment_colors(
        self, color: str | None = None, highlight: Mapping[int, str] | None = None
    ) -> list[str]:
        """Per-segment colours: ``color`` for every segment, else shades by body side;
        ``highlight`` overrides single segments (index -> colour)."""
        if color is not None:
            colors = [color] * len(self.segments)
        else:
            shade = {"left": LEFT_SHADE, "right": RIGHT_SHADE, "centre": CENTRE_SHADE}
            colors = [shade[s] for s in self.sides]
        for k, c in (highlight or {}).items():
            colors[k] = c
        return colors


def draw_pose(
    ax,
    positions: np.ndarray,
    segments: Sequence[tuple[int, int]],
    *,
    view: str = DEFAULT_VIEW,
    offset: Sequence[float] = (0.0, 0.0),
    scale: float = 1.0,
    color: str | Sequence[str] = "0.15",
    linestyle: str | Sequence[str] = "-",
    linewidth: float = 1.0,
    alpha: float = 1.0,
    zorder: float = 2.0,
    only: Iterable[int] | None = None,
) -> list:
    """Draw one pose: a line per segment (parent joint -> child joint) in the fixed view.

    ``positions`` (J, 3) world coordinates; ``offset`` and ``scale`` place the projected
    pose in data coordinates (``offset + scale * projected``). ``color`` and
    ``linestyle`` may be per segment; ``only`` draws a subset of segments. Returns the
    Line2D objects, one per drawn segment.
    """
    xy = project(positions, view) * scale + np.asarray(offset, dtype=np.float64)
    n = len(segments)
    colors = [color] * n if isinstance(color, str) else list(color)
    styles = [linestyle] * n if isinstance(linestyle, str) else list(linestyle)
    if len(colors) != n or len(styles) != n:
        raise ValueError("one colour and one line style per segment")
    keep = range(n) if only is None else sorted(set(only))
    lines = []
    for k in keep:
        a, b = segments[k]
        (line,) = ax.plot(
            xy[[a, b], 0],
            xy[[a, b], 1],
            color=colors[k],
            linestyle=styles[k],
            linewidth=linewidth,
            alpha=alpha,
            zorder=zorder,
            solid_capstyle="round",
        )
        lines.append(line)
    return lines


def pose_extent(positions: np.ndarray, view: str = DEFAULT_VIEW) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) of the projected coordinates over every pose and joint: ((2,), (2,))."""
    xy = project(positions, view).reshape(-1, 2)
    return xy.min(axis=0), xy.max(axis=0)


def draw_filmstrip(
    ax,
    model: StickModel,
    positions: np.ndarray,
    *,
    step: int = 6,
    spacing: float | None = None,
    view: str = DEFAULT_VIEW,
) -> np.ndarray:
    """Poses ``positions`` (T, J, 3) every ``step`` frames, side by side left to right,
    shaded by body side.

    Pose k (frame ``k * step``) is shifted right by ``k * spacing`` (default: the widest
    pose plus a margin). Returns the frame indices drawn; the x axis gets one tick per pose
    labelled with its frame.
    """
    frames = np.arange(0, positions.shape[0], step)
    lo, hi = pose_extent(positions[frames], view)
    if spacing is None:
        spacing = float(hi[0] - lo[0]) * 1.15 + 1e-9
    pose = {"view": view, "color": model.segment_colors(), "linewidth": 0.9}
    for k, t in enumerate(frames):
        draw_pose(ax, positions[t], model.segments, offset=(k * spacing, 0.0), **pose)
    ax.set_xticks(frames / step * spacing)
    ax.set_xticklabels([str(int(t)) for t in frames])
    ax.set_aspect("equal", adjustable="box")
    return frames

"""Reader for Acclaim Motion Capture (AMC) files, against a parsed ASF skeleton.

Layout of an AMC file::

    # comment lines                      (header only)
    :FULLY-SPECIFIED
    :DEGREES                             (or :RADIANS)
    1                                    frame number, 1, 2, 3, ... consecutively
    root tx ty tz rx ry rz               values in the ASF root ``order``
    lowerback rx ry rz                   values in that bone's ASF ``dof`` order
    ...                                  one line per bone that has dofs
    2
    ...

Notation and units used throughout:

``T``
    number of frames; ``C`` number of channels (62 for CMU skeletons).
channel
    ``"bone.dof"`` in lowercase, e.g. ``root.tx``, ``lfemur.rx``. The channel layout is
    the bone order of the lines in frame 1, each bone contributing its dofs in ASF
    order (see :func:`channel_layout`). Later frames may list the bones in another
    order; their values are put into frame 1's layout.
values
    ``root.tx/ty/tz`` are lengths in ASF length units; every other channel is an
    angle in :attr:`Motion.angle_unit` (degrees for CMU). :meth:`Motion.radians`
    converts the angle channels only.

Every frame must list exactly the bones that have dofs in the skeleton, plus ``root``;
bones without dofs (``lhipjoint``, ``rhipjoint`` in CMU) must not appear. Any defect
raises :class:`~aedmp.data.errors.ParseError` with the line number. The angle unit is
taken from ``:DEGREES``/``:RADIANS`` and falls back to the ASF's ``:units angle``.
CMU files are sampled at 120 frames per second, the default ``frame_rate``.

A file cut short is an error: inside a line by the missing terminator of its last line
(:func:`~aedmp.data.errors.check_line_structure`), at a frame boundary by
``expected_frames``, the manifest's frame count, which callers pass where they know it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from aedmp.atomic import write_text_atomic

from .asf import ROOT, Skeleton
from .errors import NUMBER_LIST_RE, ParseError, check_line_structure, parse_float, read_text

#: Frame rate of the CMU database (frames per second).
CMU_FRAME_RATE = 120.0
#: Root channels that are translations (ASF length units), not angles.
ROOT_TRANSLATION_CHANNELS = ("root.tx", "root.ty", "root.tz")
#: The header keywords, each with the angle unit it declares.
_HEADER_KEYWORDS = {":FULLY-SPECIFIED": None, ":DEGREES": "deg", ":RADIANS": "rad"}


@dataclass(frozen=True, eq=False)
class Motion:
    """One AMC trial.

    ``frames``: shape (T, C), float64, in file units (translations in ASF length units,
    angles in ``angle_unit``). ``channels``: the C channel names, column order.
    ``frame_rate``: frames per second. ``source``: file the motion came from.
    """

    frames: np.ndarray
    channels: tuple[str, ...]
    angle_unit: str
    frame_rate: float = CMU_FRAME_RATE
    source: str = "<string>"

    def __post_init__(self) -> None:
        if self.frames.ndim != 2 or self.frames.shape[1] != len(self.channels):
            raise ValueError(
                f"frames of shape {self.frames.shape} do not match {len(self.channels)} channels"
            )
        if self.angle_unit not in ("deg", "rad"):
            raise ValueError(f"angle_unit must be 'deg' or 'rad', not {self.angle_unit!r}")

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def bone_order(self) -> tuple[str, ...]:
        """Bones in channel order (``root`` first for CMU), each once."""
        return tuple(dict.fromkeys(channel.split(".", 1)[0] for channel in self.channels))

    @property
    def angle_channel_mask(self) -> np.ndarray:
        """Shape (C,) bool: True for angle channels, False for root translations."""
        return np.array([channel not in ROOT_TRANSLATION_CHANNELS for channel in self.channels])

    def radians(self) -> np.ndarray:
        """Return a (T, C) copy with angle channels in radians; translations unchanged."""
        out = np.array(self.frames, dtype=np.float64, copy=True)
        if self.angle_unit == "deg":
            mask = self.angle_channel_mask
            out[:, mask] = np.deg2rad(out[:, mask])
        return out


def bone_channel_names(skeleton: Skeleton, bone: str) -> tuple[str, ...]:
    """Channel names of one bone (``root`` included), in the order the AMC lists its values."""
    if bone == ROOT:
        return tuple(f"{ROOT}.{channel.lower()}" for channel in skeleton.root.order)
    return tuple(f"{bone}.{dof}".lower() for dof in skeleton.bones[bone].dof)


def channel_layout(skeleton: Skeleton, bone_order: Sequence[str] | None = None) -> tuple[str, ...]:
    """Channel names for bones listed in ``bone_order`` (default: root, then ASF order).

    ``bone_order`` must contain ``root`` and every bone with dofs exactly once, and no
    bone without dofs; raises ValueError otherwise.
    """
    required = (ROOT, *skeleton.dof_bones)
    order = tuple(required if bone_order is None else bone_order)
    if len(set(order)) != len(order) or set(order) != set(required):
        raise ValueError(
            f"bone order {order} is not a permutation of root and the bones with dofs {required}"
        )
    return tuple(channel for bone in order for channel in bone_channel_names(skeleton, bone))


def parse_amc(
    path: str | os.PathLike,
    skeleton: Skeleton,
    frame_rate: float = CMU_FRAME_RATE,
    *,
    expected_frames: int | None = None,
) -> Motion:
    """Parse the AMC file at ``path``. Raises ParseError (bad content) or OSError (I/O).

    ``expected_frames`` (the manifest's count for the trial, where known) makes any other
    frame count a ParseError: a file cut at a frame boundary is otherwise a valid AMC.
    """
    return parse_amc_text(
        read_text(path),
        skeleton,
        source=str(path),
        frame_rate=frame_rate,
        expected_frames=expected_frames,
    )


def parse_amc_text(
    text: str,
    skeleton: Skeleton,
    source: str = "<string>",
    frame_rate: float = CMU_FRAME_RATE,
    *,
    expected_frames: int | None = None,
) -> Motion:
    """Parse AMC content given as a string; ``source`` names it in error messages.

    See :func:`parse_amc` for ``expected_frames``.
    """
    check_line_structure(text, source)

    def fail(line: int | None, expected: str, got: str | None) -> ParseError:
        return ParseError(source, line, expected, got)

    lines = text.split("\n")
    n_lines = len(lines)

    # Header: comments and keywords up to the first frame number.
    angle_unit: str | None = None
    index = 0
    while index < n_lines:
        stripped = lines[index].strip()
        if stripped and not stripped.startswith("#"):
            if not stripped.startswith(":"):
                break
            if stripped not in _HEADER_KEYWORDS:
                raise fail(
                    index + 1,
                    "a header keyword (" + ", ".join(_HEADER_KEYWORDS) + ")",
                    stripped,
                )
            unit = _HEADER_KEYWORDS[stripped]
            if unit is not None:
                if angle_unit not in (None, unit):
                    raise fail(index + 1, "only one of :DEGREES and :RADIANS", stripped)
                angle_unit = unit
        index += 1
    if angle_unit is None:
        angle_unit = skeleton.angle_unit

    # value count per bone allowed in a frame
    arity = {
        ROOT: len(skeleton.root.order),
        **{name: len(skeleton.bones[name].dof) for name in skeleton.dof_bones},
    }
    n_bones = len(arity)

    # Frames. Value tokens are collected as strings and converted in one numpy call;
    # each token is syntax-checked per line first so that errors carry a line number.
    tokens: list[str] = []
    line_numbers: list[list[int]] = []  # per frame: line of each bone, in layout order
    bone_order: list[str] | None = None  # layout, fixed by frame 1
    slot: dict[str, int] = {}  # bone -> position in bone_order
    frame_number = 0
    frame: dict[str, tuple[list[str], int]] = {}  # bone -> (values, line), this frame
    last_content_line = index

    def close_frame(found_line: int | None, found: str | None) -> None:
        """Check that the current frame lists every bone; append its values in layout order."""
        nonlocal bone_order, slot
        if len(frame) != n_bones:
            # Name the first missing bone in the layout's order once frame 1 fixed it.
            missing = [bone for bone in (bone_order or arity) if bone not in frame]
            raise fail(found_line, f"a line for bone '{missing[0]}' in frame {frame_number}", found)
        if bone_order is None:
            bone_order = list(frame)
            slot = {bone: position for position, bone in enumerate(bone_order)}
        # Stable and linear for a frame already in layout order (every CMU frame).
        ordered = sorted(frame.items(), key=lambda item: slot[item[0]])
        for _, (values, _) in ordered:
            tokens.extend(values)
        line_numbers.append([number for _, (_, number) in ordered])

    first_frame_line = index
    for index in range(first_frame_line, n_lines):
        parts = lines[index].split()
        if not parts:
            continue
        number = index + 1
        last_content_line = number
        head = parts[0]
        if len(parts) == 1 and head.isascii() and head.isdigit():
            if frame_number:
                close_frame(number, head)
            if int(head) != frame_number + 1:
                raise fail(number, f"frame number {frame_number + 1}", head)
            frame_number += 1
            frame = {}
            continue
        if not frame_number:
            raise fail(number, "frame number 1", lines[index].strip())
        expected_count = arity.get(head)
        if expected_count is None:
            if head in skeleton.bones:
                raise fail(number, f"a bone with dofs (bone '{head}' has none)", head)
            raise fail(number, "a bone name from the skeleton or the next frame number", head)
        if head in frame:
            raise fail(
                number,
                f"each bone once per frame ('{head}' repeated in frame {frame_number})",
                head,
            )
        values = parts[1:]
        if len(values) != expected_count:
            raise fail(number, f"{expected_count} values for '{head}'", lines[index].strip())
        if NUMBER_LIST_RE.fullmatch(" ".join(values)) is None:
            for token in values:
                parse_float(token, path=source, line=number, expected=f"a number for '{head}'")
        frame[head] = (values, number)

    if not frame_number:
        raise fail(None, "at least one frame", None)
    # A frame cut short by the end of the file is reported where its next line belongs.
    close_frame(last_content_line + 1, None)
    if expected_frames is not None and frame_number != expected_frames:
        raise fail(
            None,
            f"{expected_frames} frames (the manifest's count for this trial; fewer: truncated?)",
            f"{frame_number} frames",
        )

    assert bone_order is not None  # set by the first close_frame
    channels = channel_layout(skeleton, bone_order)
    frames = np.array(tokens, dtype=np.float64).reshape(frame_number, len(channels))
    if not np.isfinite(frames).all():
        # Syntactically valid but beyond float64 range (e.g. 1e999): locate it.
        t, c = np.argwhere(~np.isfinite(frames))[0]
        bone = channels[c].split(".", 1)[0]
        line = line_numbers[t][bone_order.index(bone)]
        raise fail(int(line), f"a finite number for '{bone}'", lines[line - 1].strip())
    return Motion(
        frames=frames,
        channels=channels,
        angle_unit=angle_unit,
        frame_rate=frame_rate,
        source=source,
    )


def amc_text(motion: Motion, skeleton: Skeleton, comments: Sequence[str] = ()) -> str:
    """AMC text of ``motion`` (what :func:`parse_amc_text` reads back to the same frames).

    Comment lines, ``:FULLY-SPECIFIED``, the unit (``:DEGREES`` or ``:RADIANS``), then per
    frame its number (from 1) and one line per bone in ``motion``'s bone order. Every value
    is written by ``repr``, the shortest text that reads back as the same float64, so the
    values an operation leaves alone are the file's exactly (CMU writes ``-0.0942617`` and
    ``1.18525e-014``; fixed-point text would round them). Raises ValueError for channels
    that are not ``skeleton``'s per-bone dof layout, or non-finite values.
    """
    if channel_layout(skeleton, motion.bone_order) != tuple(motion.channels):
        raise ValueError(
            f"{motion.source}: channels {tuple(motion.channels)} are not the per-bone dof "
            f"layout of {skeleton.source}"
        )
    if not np.isfinite(motion.frames).all():
        raise ValueError(f"{motion.source}: frames contain non-finite values")
    bones = [channel.split(".", 1)[0] for channel in motion.channels]
    spans = [
        (bone, bones.index(bone), len(bones) - bones[::-1].index(bone))
        for bone in motion.bone_order
    ]
    lines = [f"# {c}" for c in comments]
    lines += [":FULLY-SPECIFIED", ":DEGREES" if motion.angle_unit == "deg" else ":RADIANS"]
    for number, row in enumerate(motion.frames.tolist(), start=1):
        lines.append(str(number))
        lines += [f"{bone} " + " ".join(map(repr, row[a:b])) for bone, a, b in spans]
    return "\n".join(lines) + "\n"


def write_amc(
    path: str | os.PathLike, motion: Motion, skeleton: Skeleton, comments: Sequence[str] = ()
) -> None:
    """Write ``motion`` as an AMC file (:func:`amc_text`), atomically."""
    write_text_atomic(path, amc_text(motion, skeleton, comments))

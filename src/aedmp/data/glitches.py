"""Tracking glitches of joint angles: physically implausible per-frame jumps (issue 25, item 5).

CMU's kicking trials (74_03-06) carry frames where the right foot's Euler angles
(``rfoot.rx``, ``rfoot.rz``) jump by 100-160° between consecutive 120 Hz frames and jump back
a few frames later: a speed of over 12 000°/s, which no foot reaches. ``np.unwrap``
(:func:`aedmp.data.preprocess.unwrap_angles`) removes only jumps of 2π, so these stay in the
data, set the channels' normalisation scale and dominate every kicking error.

Notation
--------
A trial is ``T`` frames × ``C`` channels at ``frame_rate`` Hz, angles in degrees here (the
callers convert). The *angular speed* of channel ``c`` between frames ``t`` and ``t + 1`` is
``|x[t + 1, c] - x[t, c]| * frame_rate`` in degrees per second: (T - 1, C).

A *glitch* of a channel is a run of *fast transitions* (speed above ``threshold_deg_s``),
consecutive fast transitions at most ``max_frames`` frames apart; its frames are
``first_frame .. last_frame`` (inclusive): the frames after its first fast transition up to
the frame before its last one, i.e. the displaced frames of a jump that returns. Frames
``first_frame - 1`` and ``last_frame + 1`` are the good frames either side (the anchors of
the repair). A single fast transition (a step that does not come back within
``max_frames``) is one frame long: the frame after the jump.

The threshold is never chosen on model errors: it comes from the angular-speed distribution
of the data (:func:`speed_percentiles`) and is a config key
(``preprocess.glitch_threshold_deg_s``).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from aedmp.settings import PreprocessSettings

#: Columns of ``results/data/glitches.csv`` (one row per glitch).
GLITCH_COLUMNS = ("trial", "channel", "first_frame", "last_frame", "size_deg", "speed_deg_s")
#: The repairs :func:`repair_glitches` knows (config ``preprocess.glitch_repair``).
REPAIRS = ("none", "interpolate")


@dataclass(frozen=True)
class GlitchSettings:
    """How glitches are found and handled (config ``preprocess.glitch_*``; the defaults are
    :class:`aedmp.settings.PreprocessSettings`').

    threshold_deg_s: speed (°/s) above which a frame-to-frame change is implausible;
    max_s: the longest time (s) between two fast transitions of one glitch; repair: one
    of :data:`REPAIRS`.
    """

    threshold_deg_s: float = PreprocessSettings.glitch_threshold_deg_s
    max_s: float = PreprocessSettings.glitch_max_s
    repair: str = PreprocessSettings.glitch_repair

    def __post_init__(self) -> None:
        if self.repair not in REPAIRS:
            raise ValueError(f"glitch repair must be one of {REPAIRS}, got {self.repair!r}")
        if not (self.threshold_deg_s > 0 and self.max_s > 0):
            raise ValueError(f"glitch threshold and max_s must be positive: {self}")

    def max_frames(self, frame_rate: float) -> int:
        """``max_s`` in frames at ``frame_rate`` Hz (at least 1)."""
        return max(1, int(round(self.max_s * frame_rate)))


@dataclass(frozen=True)
class Glitch:
    """One glitch of one channel (see module docstring).

    first_frame, last_frame: inclusive frame indices (0-based) of the displaced frames.
    size_deg: the largest distance (degrees) of a displaced frame from the straight line
    between the two anchor frames (the one after moved by whole turns to within half a
    turn of the one before; for a glitch that reaches the trial's end, from the frame
    before it). speed_deg_s: the fastest transition of the glitch (°/s).
    """

    trial: str
    channel: str
    first_frame: int
    last_frame: int
    size_deg: float
    speed_deg_s: float

    def as_row(self) -> dict:
        return asdict(self)


def angular_speeds(frames_deg: np.ndarray, frame_rate: float) -> np.ndarray:
    """Per-frame angular speeds (°/s): (T, C) degrees → (T - 1, C) ``|Δx| * frame_rate``."""
    frames_deg = np.asarray(frames_deg, dtype=np.float64)
    if frames_deg.ndim != 2:
        raise ValueError(f"frames must be (T, C), got shape {frames_deg.shape}")
    if not frame_rate > 0:
        raise ValueError(f"frame_rate must be positive, got {frame_rate}")
    return np.abs(np.diff(frames_deg, axis=0)) * float(frame_rate)


#: Percentiles of the angular-speed distribution recorded beside the threshold.
SPEED_PERCENTILES = (50.0, 90.0, 99.0, 99.9, 99.99)


def speed_percentiles(
    speeds: Sequence[np.ndarray], percentiles: Sequence[float] = SPEED_PERCENTILES
) -> dict[str, float]:
    """Percentiles (°/s) of every per-frame angular speed of every channel of every trial.

    speeds: arrays of any shape (each trial's (T - 1, C) speeds). Returns ``{"p50": ...,
    "p99.9": ..., "max": ...}`` and the number of speeds ``n``.
    """
    flat = np.concatenate([np.ravel(s) for s in speeds]) if speeds else np.zeros(0)
    if flat.size == 0:
        raise ValueError("no angular speed to summarise (no trial with two frames)")
    out = {f"p{q:g}": float(np.percentile(flat, q)) for q in percentiles}
    out["max"] = float(flat.max())
    out["n"] = int(flat.size)
    return out


def find_glitches(
    frames_deg: np.ndarray,
    channels: Sequence[str],
    frame_rate: float,
    threshold_deg_s: float,
    max_frames: int,
    trial: str = "?",
) -> list[Glitch]:
    """Every glitch of a trial, ordered by channel then frame.

    frames_deg: (T, C) angles in degrees (channels that are not angles must be left out by
    the caller); channels: (C,) names; threshold_deg_s: speed above which a transition is
    implausible; max_frames: the longest gap (frames) between two fast transitions of one
    glitch.
    """
    frames_deg = np.asarray(frames_deg, dtype=np.float64)
    if len(channels) != frames_deg.shape[-1]:
        raise ValueError(f"{len(channels)} channel names for {frames_deg.shape[-1]} columns")
    if not threshold_deg_s > 0 or max_frames < 1:
        raise ValueError(
            f"threshold must be > 0 and max_frames >= 1, got {threshold_deg_s}, {max_frames}"
        )
    if frames_deg.shape[0] < 2:
        return []
    speeds = angular_speeds(frames_deg, frame_rate)
    glitches = []
    for c, name in enumerate(channels):
        fast = np.flatnonzero(speeds[:, c] > threshold_deg_s)
        if fast.size == 0:
            continue
        # Split the fast transitions where two are more than max_frames apart.
        breaks = np.flatnonzero(np.diff(fast) > max_frames) + 1
        for run in np.split(fast, breaks):
            first, last = int(run[0]) + 1, max(int(run[-1]), int(run[0]) + 1)
            glitches.append(
                Glitch(
                    trial=trial,
                    channel=str(name),
                    first_frame=first,
                    last_frame=last,
                    size_deg=_displacement(frames_deg[:, c], first, last, 360.0),
                    speed_deg_s=float(speeds[run, c].max()),
                )
            )
    return glitches


def _anchors(n_frames: int, first: int, last: int) -> tuple[int, int]:
    """The good frames either side of frames first..last (clipped to the trial)."""
    return first - 1, min(last + 1, n_frames - 1)


def _turns_after(x: np.ndarray, first: int, last: int, period: float) -> float:
    """The whole turns (in units of x) to add to the frames after a glitch so that its
    anchors are within half a turn of each other.

    ``np.unwrap`` decides each frame's turn from the frame before; across a glitch that
    frame is a displaced one, so the turn it picks for the rest of the trial is arbitrary
    (74_05's right foot comes back from its glitch one turn, 360°, too high)."""
    before, after = _anchors(x.shape[0], first, last)
    if after <= last:
        return 0.0
    return float(period * np.round((x[before] - x[after]) / period))


def _bridge(x: np.ndarray, first: int, last: int, period: float) -> np.ndarray:
    """Straight line between the anchors (the one after shifted by :func:`_turns_after`),
    evaluated at frames first..last: (last - first + 1,)."""
    before, after = _anchors(x.shape[0], first, last)
    frames = np.arange(first, last + 1)
    if after <= last:  # the glitch runs to the trial's last frame: hold the frame before it
        return np.full(frames.shape, x[before])
    end = x[after] + _turns_after(x, first, last, period)
    return np.interp(frames, [before, after], [x[before], end])


def _displacement(x: np.ndarray, first: int, last: int, period: float) -> float:
    return float(np.abs(x[first : last + 1] - _bridge(x, first, last, period)).max())


def repair_glitches(
    frames: np.ndarray,
    channels: Sequence[str],
    glitches: Sequence[Glitch],
    method: str = "interpolate",
    period: float = 2 * np.pi,
) -> np.ndarray:
    """A copy of ``frames`` (T, C angles, a full turn = ``period``: 2π for radians, 360
    for degrees) with every glitch repaired.

    ``interpolate``: the frames after the glitch of its channel are first moved by the
    whole turns that bring its last anchor within half a turn of its first (see
    :func:`_turns_after`: the same rotation, the turn ``np.unwrap`` chose across the glitch
    undone); then frames first_frame..last_frame are replaced by the straight line between
    the two anchors (a glitch that reaches the trial's end holds the frame before it).
    ``none`` returns the copy unchanged.

    Why interpolation and not the Euler branch nearest the previous frame: the branch fix
    needs the bone's rotation order and all three of its channels, and mends only a flip to
    the equivalent triple; several glitches found here are single channels (``rtoes.rx``,
    one degree of freedom, has no second branch). Interpolation treats every glitch alike.
    """
    if method not in REPAIRS:
        raise ValueError(f"glitch repair must be one of {REPAIRS}, got {method!r}")
    out = np.array(frames, dtype=np.float64, copy=True)
    if method == "none":
        return out
    index = {name: i for i, name in enumerate(channels)}
    # In frame order, so that a turn moved after one glitch is seen by the next.
    for g in sorted(glitches, key=lambda g: (g.channel, g.first_frame)):
        if g.channel not in index:
            raise KeyError(f"glitch of channel {g.channel!r}, not among the frames' channels")
        c = index[g.channel]
        out[g.last_frame + 1 :, c] += _turns_after(out[:, c], g.first_frame, g.last_frame, period)
        out[g.first_frame : g.last_frame + 1, c] = _bridge(
            out[:, c], g.first_frame, g.last_frame, period
        )
    return out


def glitch_summary(
    glitches: Sequence[Glitch],
    trials: Sequence[str],
    percentiles: dict[str, float],
    settings: GlitchSettings,
    datasets: Mapping[str, Sequence[str]] | None = None,
) -> dict:
    """What ``results/metrics/glitches.json`` records: the threshold beside the speed
    percentiles it was chosen against, and the glitches counted per trial and channel, and
    per dataset of ``datasets`` (name -> its trials; a dataset without a glitch has the
    same data raw and repaired)."""
    per_trial = Counter({t: 0 for t in trials})  # in the order of trials, then any other
    per_trial.update(g.trial for g in glitches)
    per_channel = Counter(g.channel for g in glitches)
    return {
        "threshold_deg_s": settings.threshold_deg_s,
        "max_s": settings.max_s,
        "repair": settings.repair,
        "speed_percentiles_deg_s": percentiles,
        "threshold_over_p99_9": settings.threshold_deg_s / percentiles["p99.9"],
        "trials_searched": list(trials),
        "n_glitches": len(glitches),
        "per_trial": {t: n for t, n in per_trial.items() if n},
        "per_channel": dict(sorted(per_channel.items(), key=lambda kv: (-kv[1], kv[0]))),
        "glitches": [g.as_row() for g in glitches],
        "per_dataset": {
            name: sum(per_trial[t] for t in trials_of)
            for name, trials_of in (datasets or {}).items()
        },
    }

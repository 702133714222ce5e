"""AMC reader on every real CMU trial, hand-made defects and generated corruptions."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aedmp.data.amc import Motion, channel_layout, parse_amc, parse_amc_text
from aedmp.data.asf import parse_asf
from aedmp.data.errors import NUMBER_RE, ParseError

LINES_PER_FRAME = 30  # frame number + 29 bone lines in CMU files
HEADER_LINES = 3  # "#!OML:ASF ...", ":FULLY-SPECIFIED", ":DEGREES"


def _frame_counts(mirror: Path) -> dict[str, int]:
    with open(mirror / "SOURCES.tsv", newline="") as handle:
        rows = csv.DictReader(handle, delimiter="\t")
        return {row["file"]: int(row["frames"]) for row in rows if row["file"].endswith(".amc")}


@pytest.fixture(scope="module")
def skeletons(mirror: Path) -> dict:
    return {path.parent.name: parse_asf(path) for path in sorted(mirror.glob("subjects/*/*.asf"))}


@pytest.fixture(scope="module")
def skeleton35(skeletons):
    return skeletons["35"]


@pytest.fixture(scope="module")
def amc35_text(mirror: Path) -> str:
    return (mirror / "subjects/35/35_01.amc").read_bytes().decode("ascii")


def _reference_parse(text: str) -> dict[str, list[list[float]]]:
    """Deliberately naive reader: bone -> list (per frame) of its values, for cross-checking."""
    values: dict[str, list[list[float]]] = {}
    for line in text.splitlines():
        parts = line.split()
        if parts and not line.startswith(("#", ":")) and not parts[0].isdigit():
            values.setdefault(parts[0], []).append([float(v) for v in parts[1:]])
    return values


def test_every_trial_parses_with_sources_frame_count(reference_mirror: Path, skeletons) -> None:
    mirror = reference_mirror
    counts = _frame_counts(mirror)
    assert len(counts) == 41
    for relative, frames in counts.items():
        path = mirror / relative
        motion = parse_amc(path, skeletons[path.parent.name])
        assert motion.n_frames == frames, relative
        assert motion.frames.shape == (frames, 62)
        assert len(motion.bone_order) == 29
        assert motion.channels[:6] == (
            "root.tx",
            "root.ty",
            "root.tz",
            "root.rx",
            "root.ry",
            "root.rz",
        )
        assert motion.angle_unit == "deg" and motion.frame_rate == 120.0
        assert np.isfinite(motion.frames).all()


@pytest.mark.reference_mirror  # every case runs on the mirror; a fetched copy has some
@pytest.mark.parametrize("trial", ["35/35_01", "49/49_06", "143/143_23"])  # CRLF, LF, LF
def test_values_match_a_naive_reader(mirror: Path, skeletons, trial: str) -> None:
    path = mirror / f"subjects/{trial}.amc"
    if not path.exists() and not (mirror / "SOURCES.tsv").exists():
        pytest.skip(
            f"{path.name} is not among the trials fetched from CMU's site for the tests; "
            "set AEDMP_DATA_MIRROR to the reference mirror to run this case"
        )
    skeleton = skeletons[path.parent.name]
    motion = parse_amc(path, skeleton)
    reference = _reference_parse(path.read_text())
    for bone in motion.bone_order:
        columns = [motion.channels.index(f"{bone}.{dof}") for dof in _dofs(skeleton, bone)]
        np.testing.assert_array_equal(motion.frames[:, columns], np.array(reference[bone]))


def _dofs(skeleton, bone: str) -> list[str]:
    return (
        [c.lower() for c in skeleton.root.order]
        if bone == "root"
        else list(skeleton.bones[bone].dof)
    )


def test_known_values_and_layout_of_35_01(mirror: Path, skeleton35) -> None:
    motion = parse_amc(mirror / "subjects/35/35_01.amc", skeleton35)
    column = {name: index for index, name in enumerate(motion.channels)}
    assert motion.frames[0, column["root.tx"]] == 4.40047
    assert motion.frames[0, column["lfemur.rz"]] == -9.04925
    assert motion.frames[0, column["rclavicle.ry"]] == -3.22404e-015
    assert motion.frames[1, column["root.rz"]] == -7.49779
    assert motion.bone_order[:4] == ("root", "lowerback", "upperback", "thorax")
    assert motion.bone_order[-1] == "ltoes"
    assert motion.channels[6:9] == ("lowerback.rx", "lowerback.ry", "lowerback.rz")
    assert "lhipjoint" not in motion.bone_order and "rhipjoint" not in motion.bone_order
    assert motion.channels == channel_layout(skeleton35, motion.bone_order)
    assert motion.frames.dtype == np.float64


def test_radians_converts_angles_only(mirror: Path, skeleton35) -> None:
    motion = parse_amc(mirror / "subjects/35/35_01.amc", skeleton35)
    radians = motion.radians()
    column = {name: index for index, name in enumerate(motion.channels)}
    np.testing.assert_array_equal(radians[:, :3], motion.frames[:, :3])
    assert radians[0, column["lfemur.rz"]] == pytest.approx(np.deg2rad(-9.04925), rel=1e-15)
    np.testing.assert_allclose(radians[:, 3:], np.deg2rad(motion.frames[:, 3:]), rtol=1e-15)
    assert motion.frames[0, column["lfemur.rz"]] == -9.04925  # the original is left alone
    as_radians = Motion(radians, motion.channels, "rad")
    np.testing.assert_array_equal(as_radians.radians(), radians)


def test_channel_layout_default_and_invalid_orders(skeleton35) -> None:
    layout = channel_layout(skeleton35)
    assert len(layout) == 62 and layout[6:9] == ("lfemur.rx", "lfemur.ry", "lfemur.rz")
    with pytest.raises(ValueError):
        channel_layout(skeleton35, ["root", "lfemur"])
    with pytest.raises(ValueError):
        channel_layout(skeleton35, ["root", *skeleton35.dof_bones, "lhipjoint"])


def test_a_long_trial_parses_whole(mirror: Path, skeletons) -> None:
    # Its parse time is a benchmark (benchmarks/bench_amc_parse.py), not a test: a wall-clock
    # bound fails on a loaded machine and proves nothing about correctness.
    motion = parse_amc(mirror / "subjects/49/49_18.amc", skeletons["49"])
    assert motion.n_frames == 1102 and motion.frames.shape == (1102, 62)
    assert np.isfinite(motion.frames).all()


def test_line_endings_and_unit_keywords(amc35_text: str, skeleton35) -> None:
    crlf = parse_amc_text(amc35_text, skeleton35)
    lf = parse_amc_text(amc35_text.replace("\r\n", "\n").replace("\n", "  \n"), skeleton35)
    np.testing.assert_array_equal(crlf.frames, lf.frames)
    radians = parse_amc_text(amc35_text.replace(":DEGREES", ":RADIANS"), skeleton35)
    assert radians.angle_unit == "rad"
    np.testing.assert_array_equal(radians.radians(), crlf.frames)
    no_keyword = parse_amc_text(amc35_text.replace(":DEGREES\r\n", ""), skeleton35)
    assert no_keyword.angle_unit == skeleton35.angle_unit == "deg"
    with pytest.raises(ParseError) as info:
        parse_amc_text(amc35_text.replace(":DEGREES", ":DEGREES\r\n:RADIANS"), skeleton35)
    assert info.value.line == 4


def test_bones_may_change_order_between_frames(amc35_text: str, skeleton35) -> None:
    lines = amc35_text.split("\r\n")
    reordered = list(lines)
    second = slice(HEADER_LINES + LINES_PER_FRAME + 1, HEADER_LINES + 2 * LINES_PER_FRAME)
    reordered[second] = list(reversed(lines[second]))
    motion = parse_amc_text("\r\n".join(reordered), skeleton35)
    np.testing.assert_array_equal(motion.frames, parse_amc_text(amc35_text, skeleton35).frames)


# -- hand-made defects -----------------------------------------------------------------


def _edit(text: str, number: int, new: str | None) -> str:
    lines = text.split("\r\n")
    if new is None:
        del lines[number - 1]
    else:
        lines[number - 1] = new
    return "\r\n".join(lines)


@pytest.mark.parametrize(
    ("edit", "line", "fragment"),
    [
        (
            lambda t: _edit(t, 10, "upperneck 19.9076 -4.57025 1.0x3589"),
            10,
            "a number for 'upperneck'",
        ),
        (lambda t: _edit(t, 10, "upperneck 19.9076 -4.57025"), 10, "3 values for 'upperneck'"),
        (
            lambda t: _edit(t, 10, "upperneck 19.9076 -4.57025 1.0 2.0"),
            10,
            "3 values for 'upperneck'",
        ),
        (lambda t: _edit(t, 10, "upperneck 19.9076 -4.57025 nan"), 10, "a number for 'upperneck'"),
        (lambda t: _edit(t, 10, "upperneck 19.9076 -4.57025 1e999"), 10, "a finite number"),
        (lambda t: _edit(t, 10, "uppernek 19.9076 -4.57025 1.03589"), 10, "a bone name"),
        (lambda t: _edit(t, 10, "lhipjoint 19.9076 -4.57025 1.03589"), 10, "has none"),
        (lambda t: _edit(t, 10, "head 19.9076 -4.57025 1.03589"), 11, "each bone once per frame"),
        (lambda t: _edit(t, 10, None), 33, "a line for bone 'upperneck' in frame 1"),
        (lambda t: _edit(t, 34, None), 34, "each bone once per frame ('root' repeated"),
        (lambda t: _edit(t, 34, "3"), 34, "frame number 2"),
        (lambda t: _edit(t, 64, "2"), 64, "frame number 3"),
        (lambda t: _edit(t, 2, ":FULLY_SPECIFIED"), 2, "a header keyword"),
        (
            lambda t: _edit(t, 4, "root 4.40047 17.8934 -21.0986 -0.943965 -8.37963 -7.42612"),
            4,
            "frame number 1",
        ),
        (lambda t: _edit(t, 4, "2"), 4, "frame number 1"),
    ],
)
def test_hand_made_defect_reports_file_and_line(
    tmp_path: Path, amc35_text: str, skeleton35, edit, line: int, fragment: str
) -> None:
    broken = tmp_path / "broken.amc"
    broken.write_bytes(edit(amc35_text).encode("ascii"))
    with pytest.raises(ParseError) as info:
        parse_amc(broken, skeleton35)
    assert info.value.line == line
    assert fragment in info.value.expected
    assert str(info.value).startswith(f"{broken}:{line}: expected ")


def test_truncated_last_frame_and_empty_file(amc35_text: str, skeleton35) -> None:
    lines = amc35_text.split("\r\n")
    cut = "\r\n".join(lines[:20]) + "\r\n"  # frame 1 stops after line 20 (lhumerus)
    with pytest.raises(ParseError) as info:
        parse_amc_text(cut, skeleton35, source="cut.amc")
    assert info.value.line == 21 and info.value.got is None
    assert (
        str(info.value)
        == "cut.amc:21: expected a line for bone 'lfemur' in frame 1, got end of input"
    )
    cut = (
        "\r\n".join(lines[: HEADER_LINES + LINES_PER_FRAME + 20]) + "\r\n"
    )  # frame 2 stops after lhand
    with pytest.raises(
        ParseError, match=r"^<string>:54: expected a line for bone 'lfingers' in frame 2"
    ):
        parse_amc_text(cut, skeleton35)
    with pytest.raises(ParseError, match="at least one frame"):
        parse_amc_text("\r\n".join(lines[:HEADER_LINES]) + "\r\n", skeleton35)


def test_missing_file_is_an_oserror(tmp_path: Path, skeleton35) -> None:
    with pytest.raises(FileNotFoundError):
        parse_amc(tmp_path / "absent.amc", skeleton35)


# -- generated corruptions ---------------------------------------------------------------

BASE_FRAMES = 20
NON_NUMBERS = st.sampled_from(
    [
        "abc",
        "nan",
        "inf",
        "-inf",
        "Infinity",
        "1.2.3",
        "--1",
        "1e",
        "1_0",
        "\u0661",
        "0x1F",
        "1,5",
        "1e999",
        "",
    ]
) | st.text(alphabet="ghjkmopqrsuvwxz#$%&*?@!", min_size=1, max_size=4)


@pytest.fixture(scope="module")
def amc_base(amc35_text: str) -> str:
    """Header and the first 20 frames of 35_01 (CRLF), ending with a line terminator."""
    lines = amc35_text.split("\r\n")
    return "\r\n".join(lines[: HEADER_LINES + BASE_FRAMES * LINES_PER_FRAME]) + "\r\n"


def _frame_header_index(frame: int) -> int:
    """0-based line index of frame ``frame``'s number line."""
    return HEADER_LINES + (frame - 1) * LINES_PER_FRAME


@st.composite
def corrupted_amc(draw, text: str, bone_names: list[str]) -> str:
    lines = text.split("\r\n")
    offsets = np.cumsum([0] + [len(line) + 2 for line in lines]).tolist()  # start of each line
    kind = draw(
        st.sampled_from(
            [
                "truncate",
                "delete",
                "duplicate",
                "non_number",
                "swap_frames",
                "duplicate_frame_number",
                "rename",
                "add_value",
                "remove_value",
            ]
        )
    )
    frame_lines = list(range(HEADER_LINES, HEADER_LINES + BASE_FRAMES * LINES_PER_FRAME))
    bone_lines = [i for i in frame_lines if (i - HEADER_LINES) % LINES_PER_FRAME]
    if kind == "truncate":
        # Cuts that are detectable by construction: inside the header, or inside a frame
        # before the start of its last bone line (the frame then lacks that bone). Cutting
        # at a frame boundary, or inside the last number of a frame, leaves a valid file.
        frame = draw(st.integers(0, BASE_FRAMES))
        if frame == 0:
            cut = draw(st.integers(0, offsets[_frame_header_index(1)]))
        else:
            first = offsets[_frame_header_index(frame)] + 1
            last_bone_start = offsets[_frame_header_index(frame) + LINES_PER_FRAME - 1]
            cut = draw(st.integers(first, last_bone_start - 1))
        return text[:cut]
    copy = list(lines)
    if kind in ("delete", "duplicate"):
        index = draw(st.sampled_from(frame_lines))
        if kind == "delete":
            del copy[index]
        else:
            copy.insert(index, lines[index])
        return "\r\n".join(copy)
    if kind in ("swap_frames", "duplicate_frame_number"):
        first, second = draw(
            st.lists(st.integers(1, BASE_FRAMES), min_size=2, max_size=2, unique=True)
        )
        a, b = _frame_header_index(first), _frame_header_index(second)
        if kind == "swap_frames":
            copy[a], copy[b] = lines[b], lines[a]
        else:
            copy[b] = lines[a]
        return "\r\n".join(copy)
    index = draw(st.sampled_from(bone_lines))
    tokens = lines[index].split(" ")
    if kind == "rename":
        # Another real bone (then repeated in its frame), a bone without dofs, or a new name.
        name = draw(
            st.sampled_from([*bone_names, "lhipjoint", "Root", "bone7"]).filter(
                lambda n: n != tokens[0]
            )
        )
        tokens[0] = name
    elif kind == "remove_value":
        del tokens[draw(st.integers(1, len(tokens) - 1))]
    elif kind == "add_value":
        tokens.insert(draw(st.integers(1, len(tokens))), "0.5")
    else:
        position = draw(st.integers(1, len(tokens) - 1))
        assert NUMBER_RE.fullmatch(tokens[position])
        tokens[position] = draw(NON_NUMBERS)
    copy[index] = " ".join(tokens)
    return "\r\n".join(copy)


def test_base_of_corruptions_is_valid(amc_base: str, skeleton35) -> None:
    motion = parse_amc_text(amc_base, skeleton35)
    assert motion.n_frames == BASE_FRAMES


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_corrupted_amc_raises_parse_error_only(amc_base: str, skeleton35, data) -> None:
    broken = data.draw(corrupted_amc(amc_base, ["root", *skeleton35.dof_bones]))
    assert broken != amc_base
    with pytest.raises(ParseError) as info:
        parse_amc_text(broken, skeleton35, source="corrupt.amc")
    assert str(info.value).startswith("corrupt.amc")
    assert info.value.line is None or 1 <= info.value.line <= broken.count("\n") + 2

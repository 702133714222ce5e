"""ASF reader on the real CMU skeletons, hand-made defects and generated corruptions."""

from __future__ import annotations

import pickle
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aedmp.data.amc import channel_layout
from aedmp.data.asf import parse_asf, parse_asf_text
from aedmp.data.errors import NUMBER_RE, ParseError

SUBJECTS = ("12", "35", "49", "74", "120", "143")


@pytest.fixture(scope="module")
def asf35_text(mirror: Path) -> str:
    # Read bytes so that the CRLF line ends of CMU's original stay in the text.
    return (mirror / "subjects/35/35.asf").read_bytes().decode("ascii")


@pytest.mark.reference_mirror  # every subject's skeleton is on the mirror, not in a fetched copy
@pytest.mark.parametrize("subject", SUBJECTS)
def test_every_cmu_skeleton_parses(mirror: Path, subject: str) -> None:
    path = mirror / f"subjects/{subject}/{subject}.asf"
    if not path.exists() and not (mirror / "SOURCES.tsv").exists():
        pytest.skip(
            f"{path.name}: no trial of subject {subject} is fetched from CMU's site for the "
            "tests; set AEDMP_DATA_MIRROR to the reference mirror to run this case"
        )
    skeleton = parse_asf(path)
    assert skeleton.name == "VICON"
    assert skeleton.version == "1.10"
    assert skeleton.units == {"mass": 1.0, "length": 0.45, "angle": "deg"}
    assert skeleton.angle_unit == "deg"
    assert skeleton.root.order == ("TX", "TY", "TZ", "RX", "RY", "RZ")
    assert skeleton.root.axis_order == "XYZ"
    assert len(skeleton.bones) == 30
    assert [bone.id for bone in skeleton.bones.values()] == list(range(1, 31))
    # 28 bones with dofs + root = the 29 lines of every AMC frame; 62 channels in all.
    assert len(skeleton.dof_bones) == 28
    assert len(channel_layout(skeleton)) == 62
    assert skeleton.children["root"] == ("lhipjoint", "rhipjoint", "lowerback")
    assert skeleton.children["lwrist"] == ("lhand", "lthumb")
    assert skeleton.children["ltoes"] == ()
    assert set(skeleton.parent) == set(skeleton.bones)
    assert skeleton.parent["lfemur"] == "lhipjoint" and skeleton.parent["head"] == "upperneck"
    for bone in skeleton.bones.values():
        assert len(bone.limits) == len(bone.dof)
        assert np.linalg.norm(bone.direction) == pytest.approx(1.0, abs=1e-5)


def test_known_values_of_35(mirror: Path) -> None:
    skeleton = parse_asf(mirror / "subjects/35/35.asf")
    assert skeleton.source.endswith("35.asf")
    lfemur = skeleton.bones["lfemur"]
    assert lfemur.id == 2
    np.testing.assert_array_equal(lfemur.direction, [0.34202, -0.939693, 0.0])
    assert lfemur.length == 7.41015
    np.testing.assert_array_equal(lfemur.axis, [0.0, 0.0, 20.0])
    assert lfemur.axis_order == "XYZ"
    assert lfemur.dof == ("rx", "ry", "rz")
    assert lfemur.limits == ((-160.0, 20.0), (-70.0, 70.0), (-60.0, 70.0))
    lfoot = skeleton.bones["lfoot"]
    np.testing.assert_array_equal(lfoot.axis, [-90.0, 7.62852e-016, 20.0])
    assert skeleton.bones["lhipjoint"].dof == () and skeleton.bones["lhipjoint"].limits == ()
    assert skeleton.bones["lclavicle"].dof == ("ry", "rz")
    assert list(skeleton.bones)[:3] == ["lhipjoint", "lfemur", "ltibia"]
    assert skeleton.topological_order()[0] == "lhipjoint"
    assert skeleton.bones["lfemur"].direction.flags.writeable is False


def test_143_normalised_copy_has_its_own_numbers(mirror: Path) -> None:
    # 143.asf is LF with stripped trailing spaces; its bone geometry differs from 35's.
    skeleton = parse_asf(mirror / "subjects/143/143.asf")
    np.testing.assert_array_equal(
        skeleton.bones["lhipjoint"].direction, [0.693937, -0.600361, 0.397515]
    )
    assert skeleton.bones["lhipjoint"].length == 2.37164
    assert skeleton.bones["lfemur"].length == 6.18497


def test_line_endings_and_trailing_spaces_do_not_matter(asf35_text: str) -> None:
    assert "\r\n" in asf35_text and re.search(r" +\r\n", asf35_text)
    crlf = parse_asf_text(asf35_text)
    lf_stripped = parse_asf_text("\n".join(line.rstrip() for line in asf35_text.split("\r\n")))
    assert list(crlf.bones) == list(lf_stripped.bones)
    for name, bone in crlf.bones.items():
        other = lf_stripped.bones[name]
        assert (bone.id, bone.length, bone.axis_order, bone.dof, bone.limits) == (
            other.id,
            other.length,
            other.axis_order,
            other.dof,
            other.limits,
        )
        np.testing.assert_array_equal(bone.direction, other.direction)
        np.testing.assert_array_equal(bone.axis, other.axis)
    assert crlf.children == lf_stripped.children and crlf.parent == lf_stripped.parent


# -- hand-made defects: exact line numbers and file name in the message -----------------


def _replace_line(text: str, number: int, new: str) -> str:
    lines = text.split("\r\n")
    lines[number - 1] = new
    return "\r\n".join(lines)


def _delete_line(text: str, number: int) -> str:
    lines = text.split("\r\n")
    del lines[number - 1]
    return "\r\n".join(lines)


@pytest.mark.parametrize(
    ("edit", "line", "expected_fragment"),
    [
        (lambda t: _replace_line(t, 29, "     length 7.4x1015"), 29, "a number for length"),
        (lambda t: _replace_line(t, 28, "     direction 0.34202 -0.939693"), 28, "three numbers"),
        (lambda t: _replace_line(t, 8, "  angle grad"), 8, "'deg' or 'rad'"),
        (lambda t: _replace_line(t, 30, "     axis 0 0 20  XYW"), 30, "permutation of XYZ"),
        (lambda t: _replace_line(t, 31, "    dof rx ry"), 32, "2 limit pairs"),
        (lambda t: _delete_line(t, 33), 32, "3 limit pairs"),
        (lambda t: _replace_line(t, 32, "    limits (-160.0 20.0"), 32, "(lo hi)"),
        (lambda t: _replace_line(t, 32, "    limits (20.0 -160.0)"), 32, "lo <= hi"),
        (lambda t: _replace_line(t, 27, "     name lhipjoint"), 27, "unique bone name"),
        (lambda t: _replace_line(t, 26, "     id 1"), 26, "unique bone id"),
        (lambda t: _replace_line(t, 27, "     name root"), 27, "reserved 'root'"),
        (lambda t: _replace_line(t, 331, "    lwrist lhand lthumbs"), 331, "a bone from :bonedata"),
        (lambda t: _replace_line(t, 331, "    lwristx lhand lthumb"), 331, "'root' or a bone"),
        (lambda t: _replace_line(t, 331, "    lwrist lhand lfemur"), 331, "one parent per bone"),
        (lambda t: _delete_line(t, 332), 337, "hang below 'root'"),
        (
            lambda t: _delete_line(t, 35),
            35,
            "a bone field",
        ),  # 'end' missing: next 'begin' inside the block
        (lambda t: _delete_line(t, 13), 12, "root 'order'"),
        (lambda t: _replace_line(t, 3, ":version 1.10 1.11"), 3, "one version number"),
        (lambda t: _replace_line(t, 5, ":unit"), 5, "a section keyword"),
    ],
)
def test_hand_made_defect_reports_file_and_line(
    tmp_path: Path, asf35_text: str, edit, line: int, expected_fragment: str
) -> None:
    broken = tmp_path / "broken.asf"
    broken.write_bytes(edit(asf35_text).encode("ascii"))
    with pytest.raises(ParseError) as info:
        parse_asf(broken)
    error = info.value
    assert error.line == line
    assert expected_fragment in error.expected
    assert error.path == str(broken)
    assert str(error).startswith(f"{broken}:{line}: expected ")
    # Structured fields survive pickling (errors cross process boundaries in workflows).
    clone = pickle.loads(pickle.dumps(error))
    assert (clone.path, clone.line, clone.expected, clone.got, str(clone)) == (
        error.path,
        error.line,
        error.expected,
        error.got,
        str(error),
    )


def test_missing_section_and_unterminated_blocks(asf35_text: str) -> None:
    lines = asf35_text.split("\r\n")
    without_hierarchy = "\r\n".join(lines[: lines.index(":hierarchy")]) + "\r\n"
    with pytest.raises(
        ParseError, match=r"^<string>: expected a :hierarchy section, got end of input$"
    ):
        parse_asf_text(without_hierarchy)
    with pytest.raises(ParseError) as info:
        parse_asf_text("\r\n".join(lines[:-2]) + "\r\n")  # hierarchy 'end' cut off
    assert "'end' closing the hierarchy block begun at line 313" in info.value.expected
    assert info.value.got is None
    cut_in_bone = "\r\n".join(lines[:31]) + "\r\n"  # inside lfemur's block
    with pytest.raises(ParseError) as info:
        parse_asf_text(cut_in_bone, source="cut.asf")
    assert "closing the bone block begun at line 25" in info.value.expected
    assert str(info.value).startswith("cut.asf: expected")


def test_undecodable_bytes_are_a_parse_error(tmp_path: Path, asf35_text: str) -> None:
    data = asf35_text.encode("ascii").replace(b"VICON BodyBuilder", b"VICON \xff\xfeBuilder")
    broken = tmp_path / "binary.asf"
    broken.write_bytes(data)
    with pytest.raises(ParseError) as info:
        parse_asf(broken)
    assert info.value.line == 11


def test_missing_file_is_an_oserror_not_a_parse_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        parse_asf(tmp_path / "absent.asf")


# -- generated corruptions ---------------------------------------------------------------

NON_NUMBERS = st.sampled_from(
    ["abc", "nan", "NaN", "infinity", "1.2.3", "--1", "1e", "1_0", "\u0661", "0x1F", "1,5", ""]
) | st.text(alphabet="ghjkmopqrsuvwxz#$%&*?@!", min_size=1, max_size=4)


def _layout(text: str) -> tuple[list[str], list[int], list[int]]:
    """Lines of ``text`` (CRLF-split), indices whose loss or change must be detected, and
    the subset carrying fixed-arity numbers.

    Comments, the documentation body and the optional ``mass``/``length`` units may be
    deleted without making the file wrong, so they are left out of the deletions.
    """
    lines = text.split("\r\n")
    significant, numeric = [], []
    section = ""
    for index, line in enumerate(lines):
        stripped = line.strip()
        if stripped.startswith(":"):
            section = stripped.split()[0]
        if not stripped or stripped.startswith("#"):
            continue
        if section == ":documentation" and not stripped.startswith(":"):
            continue
        if section == ":units" and stripped.split()[0] in ("mass", "length"):
            numeric.append(index)
            continue
        significant.append(index)
        if NUMBER_RE.search(stripped):
            numeric.append(index)
    return lines, significant, numeric


@st.composite
def corrupted_asf(draw, text: str) -> str:
    lines, significant, numeric = _layout(text)
    kind = draw(
        st.sampled_from(
            ["truncate", "delete", "duplicate", "non_number", "rename", "add_value", "remove_value"]
        )
    )
    if kind == "truncate":
        # Any cut before the hierarchy's closing 'end' is complete leaves the file unfinished.
        last_end = text.rindex("end")
        return text[: draw(st.integers(0, last_end + 2))]
    if kind in ("delete", "duplicate"):
        index = draw(st.sampled_from(significant))
        copy = list(lines)
        if kind == "delete":
            del copy[index]
        else:
            copy.insert(index, lines[index])
        return "\r\n".join(copy)
    if kind == "rename":
        # A bone's name line or a hierarchy token gets a name no bone has.
        hierarchy_lines = significant[-25:-1]  # between the hierarchy's 'begin' and 'end'
        candidates = [i for i in significant if re.match(r"\s*name ", lines[i])] + hierarchy_lines
        index = draw(st.sampled_from(candidates))
        tokens = lines[index].split()
        position = 1 if tokens[0] == "name" else draw(st.integers(0, len(tokens) - 1))
        tokens[position] = "bone" + draw(st.text(alphabet="0123456789", min_size=1, max_size=3))
        copy = list(lines)
        copy[index] = " ".join(tokens)
        return "\r\n".join(copy)
    # Value edits on lines with numbers (and dof lists for add/remove).
    if kind in ("add_value", "remove_value"):
        pool = numeric + [i for i in significant if lines[i].strip().startswith("dof ")]
    else:
        pool = numeric
    index = draw(st.sampled_from(pool))
    line = lines[index]
    if line.strip().startswith("dof "):
        tokens = line.split()
        if kind == "remove_value":
            del tokens[draw(st.integers(1, len(tokens) - 1))]
        else:
            tokens.append(draw(st.sampled_from(["rx", "ry", "rz"])))
        new = " ".join(tokens)
    else:
        spans = [m.span() for m in NUMBER_RE.finditer(line)]
        start, end = draw(st.sampled_from(spans))
        if kind == "non_number":
            new = line[:start] + draw(NON_NUMBERS) + line[end:]
        elif kind == "add_value":
            new = line[:end] + " 1.5" + line[end:]
        else:
            new = line[:start] + line[end:]
    copy = list(lines)
    copy[index] = new
    return "\r\n".join(copy)


@pytest.fixture(scope="module")
def asf_base(mirror: Path) -> str:
    return (mirror / "subjects/35/35.asf").read_bytes().decode("ascii")


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_corrupted_asf_raises_parse_error_only(asf_base: str, data) -> None:
    broken = data.draw(corrupted_asf(asf_base))
    assert broken != asf_base
    with pytest.raises(ParseError) as info:
        parse_asf_text(broken, source="corrupt.asf")
    assert str(info.value).startswith("corrupt.asf")
    assert info.value.line is None or 1 <= info.value.line <= broken.count("\n") + 1

"""Reader for Acclaim Skeleton Files (ASF), as written by CMU's Vicon pipeline.

An ASF file describes one subject's skeleton in its rest pose:

``:version``, ``:name``
    Format version (a number, kept as text) and skeleton name.
``:units``
    ``mass`` and ``length`` scale factors and the ``angle`` unit (``deg`` or ``rad``)
    used by every angle in the ASF (bone ``axis``, root ``orientation``, ``limits``).
    For CMU, ``length 0.45`` means coordinates are in units of 1/0.45 inch.
``:documentation``
    Free text; skipped.
``:root``
    ``order`` of the six root channels in the AMC (``TX TY TZ RX RY RZ``), ``axis``
    (order in which ``orientation`` is applied), ``position`` and ``orientation``.
``:bonedata``
    ``begin``/``end`` blocks, one per bone: ``id``, ``name``, ``direction`` (unit vector
    from the bone's start to its end, in world coordinates of the rest pose),
    ``length``, ``axis ax ay az ORDER`` (the bone's local frame as Euler angles about
    X, Y, Z, applied in ORDER), ``dof`` (the AMC channels of the bone, in the order the
    AMC lists them) and ``limits`` (one ``(lo hi)`` pair per dof, possibly spread over
    several lines).
``:hierarchy``
    ``begin``/``end`` block of ``parent child child ...`` lines.

The reader is strict: anything it cannot account for raises
:class:`~aedmp.data.errors.ParseError` with the file, line and what was expected. In
particular every section except ``:documentation`` is required, every bone block must
have ``id``, ``name``, ``direction``, ``length`` and ``axis``, a bone with ``dof`` must
give exactly one limit pair per dof, bone dofs must be rotations (``rx``, ``ry``,
``rz``: the only ones CMU uses and :mod:`aedmp.data.skeleton` implements), and every
bone must hang below ``root`` in the hierarchy. Optional Acclaim bone fields
``bodymass``/``cofmass`` are checked and dropped; a ``:skin`` section is skipped like
``:documentation``. LF and CRLF line ends and trailing whitespace are all accepted; the
last line must be terminated too (see :func:`~aedmp.data.errors.check_line_structure`).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import (
    NUMBER_PATTERN,
    ParseError,
    check_line_structure,
    parse_float,
    parse_int,
    read_text,
)

ANGLE_UNITS = ("deg", "rad")
#: Rotational dofs a bone may have (about its local X, Y, Z axes).
BONE_DOFS = ("rx", "ry", "rz")
#: The six root channels; ``order`` in ``:root`` is a permutation of them.
ROOT_CHANNELS = ("TX", "TY", "TZ", "RX", "RY", "RZ")
ROOT = "root"

_LIMIT_VALUE = rf"(?:[+-]?inf|{NUMBER_PATTERN})"
_LIMIT_PAIR_RE = re.compile(rf"\(\s*({_LIMIT_VALUE})\s+({_LIMIT_VALUE})\s*\)")
_LIMIT_PAIRS_RE = re.compile(rf"(?:\s*\(\s*{_LIMIT_VALUE}\s+{_LIMIT_VALUE}\s*\))*\s*")


@dataclass(frozen=True, eq=False)
class Bone:
    """One ``:bonedata`` block.

    ``direction``: shape (3,), rest-pose direction in world coordinates (unit length
    in CMU files). ``length``: in ASF length units. ``axis``: shape (3,), Euler angles
    about X, Y, Z in the file's angle unit, composed in ``axis_order`` (e.g. ``"XYZ"``).
    ``dof``: lowercase rotational channels in AMC order; ``limits``: one (lo, hi) pair
    per dof, in the file's angle unit (``±inf`` allowed).
    """

    id: int
    name: str
    direction: np.ndarray
    length: float
    axis: np.ndarray
    axis_order: str
    dof: tuple[str, ...]
    limits: tuple[tuple[float, float], ...]


@dataclass(frozen=True, eq=False)
class Root:
    """The ``:root`` section.

    ``order``: uppercase root channels in AMC order, a permutation of
    ``TX TY TZ RX RY RZ``. ``axis_order``: order in which ``orientation`` is applied.
    ``position``: shape (3,), ASF length units. ``orientation``: shape (3,), Euler
    angles about X, Y, Z in the file's angle unit.
    """

    order: tuple[str, ...]
    axis_order: str
    position: np.ndarray
    orientation: np.ndarray


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A parsed ASF file.

    ``units``: e.g. ``{"mass": 1.0, "length": 0.45, "angle": "deg"}``.
    ``bones``: name -> :class:`Bone`, in file order (``root`` is not a bone).
    ``children``: every node (``"root"`` and each bone) -> its children in hierarchy
    order (empty tuple for leaves). ``parent``: bone name -> parent name.
    """

    name: str
    units: dict
    angle_unit: str
    root: Root
    bones: dict[str, Bone]
    children: dict[str, tuple[str, ...]]
    parent: dict[str, str]
    source: str
    version: str

    def topological_order(self) -> tuple[str, ...]:
        """Bone names, every parent before its children (depth-first from root)."""
        order: list[str] = []
        stack = list(reversed(self.children[ROOT]))
        while stack:
            name = stack.pop()
            order.append(name)
            stack.extend(reversed(self.children[name]))
        return tuple(order)

    @property
    def dof_bones(self) -> tuple[str, ...]:
        """Names of bones with at least one dof (those that appear in AMC frames)."""
        return tuple(name for name, bone in self.bones.items() if bone.dof)


_LINE_TEXT = object()  # ``got`` of _AsfParser.fail: the text of the offending line


@dataclass(frozen=True)
class _Line:
    number: int  # 1-based, counting "\n"
    text: str  # stripped of surrounding whitespace (including "\r")
    tokens: tuple[str, ...]


def parse_asf(path: str | os.PathLike) -> Skeleton:
    """Parse the ASF file at ``path``. Raises ParseError (bad content) or OSError (I/O)."""
    return parse_asf_text(read_text(path), source=str(path))


def parse_asf_text(text: str, source: str = "<string>") -> Skeleton:
    """Parse ASF content given as a string; ``source`` names it in error messages."""
    check_line_structure(text, source)
    return _AsfParser(text, source).parse()


class _AsfParser:
    """Single-use recursive-descent reader over the significant lines of one file."""

    REQUIRED_SECTIONS = (":version", ":name", ":units", ":root", ":bonedata", ":hierarchy")
    #: The root's fields, all required, in :class:`Root`'s order.
    ROOT_FIELDS = ("order", "axis", "position", "orientation")
    #: A bone block's required fields, in :class:`Bone`'s order.
    REQUIRED_BONE_FIELDS = ("id", "name", "direction", "length", "axis")

    def __init__(self, text: str, source: str) -> None:
        self.source = source
        self.lines: list[_Line] = []
        for number, raw in enumerate(text.split("\n"), start=1):
            stripped = raw.strip()
            if stripped and not stripped.startswith("#"):
                self.lines.append(_Line(number, stripped, tuple(stripped.split())))
        self.pos = 0
        self.version = ""
        self.name = ""
        self.units: dict = {}
        self.root: Root | None = None
        self.bones: dict[str, Bone] = {}
        self.hierarchy: list[_Line] = []
        self.hierarchy_end: _Line | None = None

    # -- helpers -------------------------------------------------------------------
    def fail(
        self, line: _Line | int | None, expected: str, got: str | None | object = _LINE_TEXT
    ) -> ParseError:
        """The ParseError at ``line``; ``got`` defaults to the line's text (None: no line,
        the input ended)."""
        if got is _LINE_TEXT:
            got = line.text if isinstance(line, _Line) else None
        number = line.number if isinstance(line, _Line) else line
        return ParseError(self.source, number, expected, got)

    def peek(self) -> _Line | None:
        return self.lines[self.pos] if self.pos < len(self.lines) else None

    def body(self) -> Iterator[_Line]:
        """Yield (and consume) lines up to the next section keyword."""
        while (line := self.peek()) is not None and not line.tokens[0].startswith(":"):
            self.pos += 1
            yield line

    def expect_no_body(self, keyword: str) -> None:
        for line in self.body():
            raise self.fail(line, f"a section keyword after the one-line {keyword}")

    def number(self, line: _Line, token: str, what: str) -> float:
        return parse_float(token, path=self.source, line=line.number, expected=what)

    def floats(self, line: _Line, tokens: tuple[str, ...], what: str) -> np.ndarray:
        array = np.array([self.number(line, token, what) for token in tokens], dtype=np.float64)
        array.setflags(write=False)  # the dataclasses are frozen; so are their arrays
        return array

    def arity(self, line: _Line, count: int, what: str) -> tuple[str, ...]:
        """Arguments after the line's keyword, which must be exactly ``count`` of them."""
        args = line.tokens[1:]
        if len(args) != count:
            raise self.fail(line, f"'{line.tokens[0]}' followed by {what}")
        return args

    # -- top level -----------------------------------------------------------------
    def parse(self) -> Skeleton:
        sections: dict[str, Callable[[_Line], None]] = {
            ":version": self.section_version,
            ":name": self.section_name,
            ":units": self.section_units,
            ":documentation": self.section_skipped,
            ":skin": self.section_skipped,
            ":root": self.section_root,
            ":bonedata": self.section_bonedata,
            ":hierarchy": self.section_hierarchy,
        }
        seen: dict[str, int] = {}
        while (line := self.peek()) is not None:
            keyword = line.tokens[0]
            if keyword not in sections:
                raise self.fail(line, "a section keyword (" + ", ".join(sections) + ")")
            if keyword in seen:
                raise self.fail(line, f"{keyword} only once (first at line {seen[keyword]})")
            seen[keyword] = line.number
            self.pos += 1
            sections[keyword](line)
        for keyword in self.REQUIRED_SECTIONS:
            if keyword not in seen:
                raise self.fail(None, f"a {keyword} section", None)
        children, parent = self.resolve_hierarchy()
        assert self.root is not None  # guaranteed: ":root" is required and always sets it
        skeleton = Skeleton(
            name=self.name,
            units=dict(self.units),
            angle_unit=self.units["angle"],
            root=self.root,
            bones=dict(self.bones),
            children=children,
            parent=parent,
            source=self.source,
            version=self.version,
        )
        # Every bone must be reachable from root; this also rules out cycles (each bone has
        # one parent, so a cycle is never reached from root).
        reached = set(skeleton.topological_order())
        for name in self.bones:
            if name not in reached:
                raise self.fail(
                    self.hierarchy_end, "every bone to hang below 'root' in :hierarchy", name
                )
        return skeleton

    # -- sections ------------------------------------------------------------------
    def section_version(self, line: _Line) -> None:
        (version,) = self.arity(line, 1, "one version number")
        self.number(line, version, "a version number")
        self.version = version
        self.expect_no_body(":version")

    def section_name(self, line: _Line) -> None:
        if len(line.tokens) < 2:
            raise self.fail(line, "':name' followed by the skeleton name")
        self.name = " ".join(line.tokens[1:])
        self.expect_no_body(":name")

    def section_skipped(self, line: _Line) -> None:
        for _ in self.body():
            pass

    def section_units(self, line: _Line) -> None:
        self.arity(line, 0, "nothing (units go on the following lines)")
        for entry in self.body():
            key = entry.tokens[0]
            if key not in ("mass", "length", "angle"):
                raise self.fail(entry, "a units entry 'mass X', 'length X' or 'angle deg|rad'")
            if key in self.units:
                raise self.fail(entry, f"units '{key}' only once")
            (value,) = self.arity(entry, 1, "one value")
            if key == "angle":
                if value not in ANGLE_UNITS:
                    raise self.fail(entry, "angle unit 'deg' or 'rad'", value)
                self.units[key] = value
            else:
                scale = self.number(entry, value, f"a number for {key}")
                if scale <= 0:
                    raise self.fail(entry, f"a positive {key} scale", value)
                self.units[key] = scale
        if "angle" not in self.units:
            raise self.fail(line, "an 'angle deg|rad' entry in :units")

    def section_root(self, line: _Line) -> None:
        self.arity(line, 0, "nothing (root fields go on the following lines)")
        fields: dict[str, Any] = {}
        for entry in self.body():
            key = entry.tokens[0]
            if key in fields:
                raise self.fail(entry, f"root field '{key}' only once")
            if key == "order":
                order = tuple(token.upper() for token in entry.tokens[1:])
                if sorted(order) != sorted(ROOT_CHANNELS):
                    raise self.fail(
                        entry, "root order: a permutation of " + " ".join(ROOT_CHANNELS)
                    )
                fields[key] = order
            elif key == "axis":
                (axis_order,) = self.arity(entry, 1, "a rotation order such as XYZ")
                fields[key] = self.rotation_order(entry, axis_order)
            elif key in ("position", "orientation"):
                values = self.arity(entry, 3, "three numbers")
                fields[key] = self.floats(entry, values, f"a number in root {key}")
            else:
                raise self.fail(entry, "a root field (order, axis, position, orientation)")
        for key in self.ROOT_FIELDS:
            if key not in fields:
                raise self.fail(line, f"a root '{key}' line")
        self.root = Root(*(fields[key] for key in self.ROOT_FIELDS))

    def rotation_order(self, line: _Line, token: str) -> str:
        order = token.upper()
        if sorted(order) != ["X", "Y", "Z"]:
            raise self.fail(line, "a rotation order: a permutation of XYZ", token)
        return order

    def section_bonedata(self, line: _Line) -> None:
        self.arity(line, 0, "nothing (bone blocks go on the following lines)")
        ids: dict[int, int] = {}
        while (begin := self.peek()) is not None and not begin.tokens[0].startswith(":"):
            self.pos += 1
            if begin.tokens != ("begin",):
                raise self.fail(begin, "'begin' opening a bone block")
            bone, id_line = self.bone_block(begin)
            first_id = ids.setdefault(bone.id, id_line.number)
            if first_id != id_line.number:
                raise self.fail(
                    id_line,
                    f"a unique bone id ({bone.id} already used at line {first_id})",
                    str(bone.id),
                )
            self.bones[bone.name] = bone

    def bone_block(self, begin: _Line) -> tuple[Bone, _Line]:
        """Parse one block after its 'begin'; return the bone and its 'id' line."""
        fields: dict[str, Any] = {}  # field keyword -> parsed value (also catches repeats)
        limits: list[tuple[float, float]] = []
        limits_line: _Line | None = None
        id_line = axis_order = None
        while True:
            entry = self.peek()
            if entry is None or entry.tokens[0].startswith(":"):
                raise self.fail(entry, f"'end' closing the bone block begun at line {begin.number}")
            self.pos += 1
            key = entry.tokens[0]
            if entry.tokens == ("end",):
                break
            if key in fields:
                raise self.fail(entry, f"bone field '{key}' only once per block")
            if key == "id":
                (token,) = self.arity(entry, 1, "one integer")
                fields[key] = parse_int(
                    token, path=self.source, line=entry.number, expected="an integer bone id"
                )
                id_line = entry
            elif key == "name":
                (name,) = self.arity(entry, 1, "one bone name")
                self.check_bone_name(entry, name)
                fields[key] = name
            elif key == "direction":
                values = self.arity(entry, 3, "three numbers")
                fields[key] = self.floats(entry, values, "a number in direction")
            elif key == "length":
                (token,) = self.arity(entry, 1, "one number")
                length = self.number(entry, token, "a number for length")
                if length < 0:
                    raise self.fail(entry, "a non-negative bone length", token)
                fields[key] = length
            elif key == "axis":
                *values, order = self.arity(entry, 4, "three angles and a rotation order")
                fields[key] = self.floats(entry, tuple(values), "an angle in axis")
                axis_order = self.rotation_order(entry, order)
            elif key == "dof":
                dof = tuple(token.lower() for token in entry.tokens[1:])
                if not dof or any(d not in BONE_DOFS for d in dof) or len(set(dof)) != len(dof):
                    raise self.fail(entry, "dof: distinct rotations among rx ry rz")
                fields[key] = dof
            elif key == "limits":
                if "dof" not in fields:
                    raise self.fail(entry, "a 'dof' line before 'limits'")
                limits_line = entry
                limits.extend(self.limit_pairs(entry, entry.text[len("limits") :]))
                # Further pairs continue on following lines that start with "(".
                while (more := self.peek()) is not None and more.text.startswith("("):
                    self.pos += 1
                    limits.extend(self.limit_pairs(more, more.text))
                fields[key] = True
            elif key in ("bodymass", "cofmass"):
                (token,) = self.arity(entry, 1, "one number")
                fields[key] = self.number(entry, token, f"a number for {key}")
            else:
                raise self.fail(
                    entry, "a bone field (id, name, direction, length, axis, dof, limits) or 'end'"
                )
        end = entry
        for key in self.REQUIRED_BONE_FIELDS:
            if key not in fields:
                raise self.fail(
                    end, f"a '{key}' line in the bone block begun at line {begin.number}"
                )
        dof: tuple[str, ...] = fields.get("dof", ())
        if dof and limits_line is None:
            raise self.fail(end, f"a 'limits' line for dof {' '.join(dof)}")
        if limits_line is not None and len(limits) != len(dof):
            raise self.fail(
                limits_line,
                f"{len(dof)} limit pairs, one per dof ({' '.join(dof)})",
                f"{len(limits)} pairs",
            )
        assert id_line is not None and axis_order is not None  # set with the required id/axis
        values = (fields[key] for key in self.REQUIRED_BONE_FIELDS)
        return Bone(*values, axis_order=axis_order, dof=dof, limits=tuple(limits)), id_line

    def check_bone_name(self, line: _Line, name: str) -> None:
        if name == ROOT:
            raise self.fail(line, "a bone name other than the reserved 'root'", name)
        for existing in self.bones:
            # Channel names are lowercased, so names differing only in case would collide.
            if existing.lower() == name.lower():
                raise self.fail(line, f"a unique bone name ('{existing}' already defined)", name)

    def limit_pairs(self, line: _Line, text: str) -> list[tuple[float, float]]:
        if _LIMIT_PAIRS_RE.fullmatch(text) is None:
            raise self.fail(line, "limit pairs of the form (lo hi)")
        pairs = []
        for match in _LIMIT_PAIR_RE.finditer(text):
            lo, hi = (float(value) for value in match.groups())
            if lo > hi:
                raise self.fail(line, "a limit pair with lo <= hi", match.group(0))
            pairs.append((lo, hi))
        return pairs

    def section_hierarchy(self, line: _Line) -> None:
        self.arity(line, 0, "nothing (the hierarchy block goes on the following lines)")
        begin = self.peek()
        if begin is None or begin.tokens != ("begin",):
            raise self.fail(begin, "'begin' opening the hierarchy block")
        self.pos += 1
        for entry in self.body():
            if entry.tokens == ("end",):
                self.hierarchy_end = entry
                break
            if len(entry.tokens) < 2:
                raise self.fail(entry, "a hierarchy line 'parent child [child ...]'")
            self.hierarchy.append(entry)
        if self.hierarchy_end is None:
            found = self.peek()
            raise self.fail(
                found, f"'end' closing the hierarchy block begun at line {begin.number}"
            )
        for extra in self.body():
            raise self.fail(extra, "a section keyword after the hierarchy block's 'end'")

    def resolve_hierarchy(self) -> tuple[dict[str, tuple[str, ...]], dict[str, str]]:
        """Check the recorded hierarchy lines against the bones; build children/parent maps."""
        children: dict[str, list[str]] = {ROOT: [], **{name: [] for name in self.bones}}
        parent: dict[str, str] = {}
        parent_line: dict[str, int] = {}
        for entry in self.hierarchy:
            head, *kids = entry.tokens
            if head not in children:
                raise self.fail(entry, "a parent that is 'root' or a bone from :bonedata", head)
            for kid in kids:
                if kid not in self.bones:
                    raise self.fail(entry, "a child that is a bone from :bonedata", kid)
                if kid in parent:
                    raise self.fail(
                        entry,
                        f"one parent per bone ('{kid}' is already a child of '{parent[kid]}' at line {parent_line[kid]})",
                        kid,
                    )
                parent[kid] = head
                parent_line[kid] = entry.number
                children[head].append(kid)
        return {name: tuple(kids) for name, kids in children.items()}, parent

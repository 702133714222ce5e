"""Packaging: pyproject.toml declares what the code imports, environment.txt pins all of it.

Imports are read with :mod:`ast` (``import``, ``from``, and ``importlib.import_module`` of a
constant), mapped to distributions through the installed packages' metadata, and compared
group by group: ``src/aedmp`` with the runtime dependencies, the workflow (Snakefile, rule
files, scripts) with runtime + ``[workflow]``, tests and benchmarks with everything.
"""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# Declared but never imported, each with the reason it is needed.
NOT_IMPORTED = {
    "tabulate": "pandas' DataFrame.to_markdown (aedmp.tables)",
    "pillow": "matplotlib's PillowWriter writes the GIFs (aedmp.figures.animation)",
    "jsonschema": "the Snakefile's validate() of the configuration",
    "snakemake-executor-plugin-slurm": "the executor of profiles/slurm",
    "pygments": "snakemake --report (make reproduce's HTML report)",
    "pytransform3d": "movement_primitives.dmp imports it without declaring it",
    "ruff": "make lint",
    "snakefmt": "make lint (snakefmt --check on the rule files)",
    "cosmic-ray": "benchmarks/mutation.sh (mutation score of the science code)",
}


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def requirement_name(requirement: str) -> str:
    return canonical(re.match(r"[A-Za-z0-9][A-Za-z0-9._-]*", requirement).group(0))


def release(version: str) -> tuple[int, ...]:
    return tuple(
        int(part) for part in re.match(r"[0-9]+(?:\.[0-9]+)*", version).group(0).split(".")
    )


@pytest.fixture(scope="module")
def project() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["project"]


@pytest.fixture(scope="module")
def groups(project) -> dict[str, dict[str, str]]:
    """``{"runtime" | "workflow" | "test": {distribution: requirement}}``."""
    declared = {"runtime": project["dependencies"], **project["optional-dependencies"]}
    return {
        group: {requirement_name(r): r for r in requirements}
        for group, requirements in declared.items()
    }


@pytest.fixture(scope="module")
def lock() -> dict[str, str]:
    pins = {}
    for line in (REPO / "environment.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, sep, version = line.partition("==")
            assert sep and version, f"environment.txt: {line!r} is not pinned with =="
            pins[canonical(name)] = version
    return pins


def imported_modules(path: Path) -> set[str]:
    """Top-level names of the absolute imports in a Python file (or Snakemake file)."""
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".smk" or path.name == "Snakefile":  # not Python: read import lines
        return set(re.findall(r"^\s*(?:import|from)\s+([A-Za-z_]\w*)", text, re.MULTILINE))
    names = set()
    for node in ast.walk(ast.parse(text, str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module)
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
        ):
            names.add(node.args[0].value)
    return {name.split(".")[0] for name in names}


def third_party_distributions(paths: list[Path]) -> dict[str, set[Path]]:
    """``{distribution: files importing it}`` for imports outside stdlib and this project."""
    local = {
        p.stem for folder in ("tests", "benchmarks", "tools") for p in (REPO / folder).glob("*.py")
    }
    first_party = {"aedmp", *local}
    distributions = metadata.packages_distributions()
    found: dict[str, set[Path]] = {}
    for path in paths:
        for module in imported_modules(path) - first_party - set(sys.stdlib_module_names):
            assert module in distributions, f"{path.name} imports {module}: not installed"
            for dist in distributions[module]:
                found.setdefault(canonical(dist), set()).add(path.relative_to(REPO))
    return found


SRC = sorted((REPO / "src/aedmp").rglob("*.py"))
WORKFLOW = [
    REPO / "Snakefile",
    *sorted((REPO / "workflow/rules").glob("*.smk")),
    *sorted((REPO / "workflow/scripts").glob("*.py")),
]
TESTS = [
    *sorted((REPO / "tests").rglob("*.py")),
    *sorted((REPO / "benchmarks").rglob("*.py")),
    *sorted((REPO / "tools").rglob("*.py")),
]


def test_every_import_is_declared_in_its_group(groups):
    allowed = {"runtime": groups["runtime"]}
    allowed["workflow"] = {**allowed["runtime"], **groups["workflow"]}
    allowed["test"] = {**allowed["workflow"], **groups["test"]}
    for group, paths in (("runtime", SRC), ("workflow", WORKFLOW), ("test", TESTS)):
        undeclared = {
            dist: sorted(map(str, files))
            for dist, files in third_party_distributions(paths).items()
            if dist not in allowed[group]
        }
        assert not undeclared, f"imported but not declared for {group}: {undeclared}"


def test_every_dependency_is_imported_by_its_group_or_explained(groups):
    imported = {
        "runtime": third_party_distributions(SRC),
        "workflow": third_party_distributions(WORKFLOW),
        "test": third_party_distributions(TESTS),
    }
    unused = {
        dist
        for group, declared in groups.items()
        for dist in declared
        if dist not in imported[group] and dist not in NOT_IMPORTED
    }
    assert not unused, f"declared but imported nowhere in their group: {sorted(unused)}"
    stale = set(NOT_IMPORTED) - {d for declared in groups.values() for d in declared}
    assert not stale, f"NOT_IMPORTED lists undeclared packages: {sorted(stale)}"


def test_lock_pins_exactly_the_declared_dependencies(groups, lock):
    declared = {dist: r for group in groups.values() for dist, r in group.items()}
    assert sorted(lock) == sorted(declared)
    for dist, requirement in declared.items():
        bound = re.fullmatch(r"[A-Za-z0-9._-]+>=([0-9.]+)", requirement.replace(" ", ""))
        assert bound, f"{requirement!r}: expected a lower bound only (NAME>=VERSION)"
        assert release(lock[dist]) >= release(bound.group(1)), (dist, lock[dist], requirement)


def test_installed_torch_is_the_locked_cpu_build(lock):
    import torch

    assert release(metadata.version("torch")) == release(lock["torch"])
    assert torch.version.cuda is None, "a CUDA build of torch was installed"


def test_installed_versions_are_the_lock(lock):
    # A local version label (torch's "+cpu") is the build, not another release.
    installed = {dist: metadata.version(dist).split("+")[0] for dist in lock}
    assert installed == lock


def test_citation_cff_names_this_version_and_the_paper():
    """CITATION.cff: the package's version, and the paper's title and authors as printed."""
    import yaml

    import aedmp

    citation = yaml.safe_load((REPO / "CITATION.cff").read_text(encoding="utf-8"))
    assert citation["cff-version"] == "1.2.0"
    assert {"message", "title", "authors", "type"} <= set(citation)
    assert str(citation["version"]) == aedmp.__version__ == metadata.version("aedmp")
    paper = citation["preferred-citation"]
    assert paper["year"] == 2015 and "Humanoid" in paper["collection-title"]
    paper_file = REPO.parent / "shared/paper/ae-dmp-paper.md"  # beside the clone, as the data
    if not paper_file.is_file():
        pytest.skip(f"{paper_file} not found: title and authors not compared with the paper")
    # The paper file's first non-empty lines: its title, then its authors.
    title, authors = [line.strip() for line in paper_file.read_text().splitlines() if line.strip()][
        :2
    ]
    assert paper["title"] == title
    assert [f"{a['given-names']} {a['family-names']}" for a in paper["authors"]] == authors.split(
        ", "
    )


def test_wheel_ships_py_typed_the_license_and_the_version(tmp_path):
    """The built wheel: ``aedmp/py.typed`` (PEP 561), LICENSE, MIT and aedmp.__version__."""
    import shutil
    import subprocess
    import zipfile

    import aedmp

    source = tmp_path / "source"  # a copy: an in-tree build would write build/ into the clone
    shutil.copytree(
        REPO / "src", source / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info")
    )
    for name in ("pyproject.toml", "LICENSE", "README.md"):
        shutil.copy(REPO / name, source / name)
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
        + ["--wheel-dir", str(tmp_path / "dist"), str(source)],
        check=True,
        timeout=300,
    )
    (wheel,) = (tmp_path / "dist").glob("aedmp-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        info = f"aedmp-{aedmp.__version__}.dist-info"
        meta = archive.read(f"{info}/METADATA").decode()
    assert "aedmp/py.typed" in names and "aedmp/__main__.py" in names
    assert f"{info}/licenses/LICENSE" in names
    assert f"\nVersion: {aedmp.__version__}\n" in meta and "\nLicense-Expression: MIT\n" in meta

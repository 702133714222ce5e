"""README.md and docs/*.md name only files, rules and modules that exist, and the README stays
a five-minute read (at most 200 lines).

Outputs (`results/...`, `resources/...`) are written by a run and are not checked; a named
source path, a relative Markdown link, a rule (`rule NAME`, or the rule column of the
paper → code table) and an `aedmp.` module must exist in the repository.
"""

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
README_MAX_LINES = 200

# Top-level entries of the repository that a backticked path may start with; anything else in
# backticks (results/..., a config key, a command) is not a source path.
SOURCE_ROOTS = (
    "src/",
    "workflow/",
    "config/",
    "tests/",
    "benchmarks/",
    "tools/",
    "docs/",
    "profiles/",
    ".ci/",
    ".github/",
)
SOURCE_FILES = {
    "Snakefile",
    "Makefile",
    "LICENSE",
    "CITATION.cff",
    "environment.txt",
    "pyproject.toml",
    "README.md",
}
# Path text that stands for many files or a generated one rather than naming one.
PLACEHOLDER = re.compile(r"[{}<>…]|\.\.\.|\bNAME\b|\bTRAINSET\b")


def page_text(page: Path) -> str:
    """The page without its fenced code blocks (commands, not claims about the tree)."""
    return re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)


def backticked(text: str) -> list[str]:
    return re.findall(r"`([^`\n]+)`", text)


def named_source_paths(text: str) -> set[str]:
    paths = set()
    for span in backticked(text):
        candidate = span.split(":")[0].strip()  # `file.py`: `function`
        if " " in candidate or PLACEHOLDER.search(candidate):
            continue
        if candidate in SOURCE_FILES or candidate.startswith(SOURCE_ROOTS):
            paths.add(candidate.rstrip("/"))
    return paths


def defined_rules() -> set[str]:
    rules = set()
    for smk in [REPO / "Snakefile", *(REPO / "workflow/rules").glob("*.smk")]:
        text = smk.read_text()
        rules |= set(re.findall(r"^(?:rule|checkpoint) (\w+):", text, flags=re.M))
        rules |= set(re.findall(r"^use rule \w+ as (\w+)", text, flags=re.M))
    return rules


def named_rules(text: str) -> set[str]:
    """Rules named as such: `rule X`, `rules X, Y` (and `Rules (...): X`), and the rule column of
    the paper → code table (its last column)."""
    names = set(re.findall(r"\brule `(\w+)`", text))
    # "Rules (`workflow/rules/x.smk`): `a` for ..., `b` for ...": the names up to the sentence's end
    for match in re.finditer(r"\b[Rr]ules(?: \([^)]*\))?: ([^\n]*)", text):
        names |= set(re.findall(r"`(\w+)`", match.group(1).split(". ")[0]))
    table = text.split("### Paper → code", 1)
    if len(table) == 2:
        for row in table[1].strip().split("\n\n", 1)[0].splitlines()[2:]:
            rule_cell = re.sub(r"\(variants? [^)]*\)", "", row.strip().strip("|").split("|")[-1])
            names |= {name for name in re.findall(r"`(\w+)`", rule_cell)}
    return names


def named_modules(text: str) -> set[str]:
    return {span for span in backticked(text) if re.fullmatch(r"aedmp(\.\w+)+", span)}


def module_exists(dotted: str) -> bool:
    """`aedmp.a.b` is a module or package under src/, or a name defined in its parent module."""
    parts = dotted.split(".")
    base = REPO / "src" / Path(*parts)
    if base.with_suffix(".py").is_file() or (base / "__init__.py").is_file():
        return True
    parent = REPO / "src" / Path(*parts[:-1])
    for source in (parent.with_suffix(".py"), parent / "__init__.py"):
        if source.is_file() and re.search(rf"\b{re.escape(parts[-1])}\b", source.read_text()):
            return True
    return False


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(REPO).as_posix())
def test_named_source_paths_exist(page):
    text = page_text(page)
    missing = sorted(
        path for path in named_source_paths(text) if not any(REPO.glob(path.lstrip("/")))
    )
    assert not missing, f"{page.name} names files that do not exist: {missing}"


def anchors(page: Path) -> set[str]:
    """GitHub's heading anchors of a page: lower case, punctuation dropped, spaces to hyphens
    (a repeated heading gets -1, -2, ...)."""
    seen: dict[str, int] = {}
    for heading in re.findall(r"^#+ (.+)$", page_text(page), flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-")
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        seen.setdefault(f"{slug}-{count}" if count else slug, 1)
    return set(seen)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(REPO).as_posix())
def test_relative_links_resolve(page):
    text = page_text(page)
    broken = []
    for target, anchor in re.findall(r"\]\(([^)#\s]*)(?:#([^)\s]*))?\)", text):
        if "://" in target or target.startswith("results/"):
            continue
        linked = (page.parent / target) if target else page
        if not linked.exists():
            broken.append(target)
        elif anchor and linked.suffix == ".md" and anchor not in anchors(linked):
            broken.append(f"{target}#{anchor}")
    assert not broken, f"{page.name} links to files or headings that do not exist: {broken}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(REPO).as_posix())
def test_named_rules_and_modules_exist(page):
    text = page_text(page)
    unknown_rules = sorted(named_rules(text) - defined_rules())
    assert not unknown_rules, f"{page.name} names rules the workflow lacks: {unknown_rules}"
    unknown_modules = sorted(m for m in named_modules(text) if not module_exists(m))
    assert not unknown_modules, f"{page.name} names modules src/ lacks: {unknown_modules}"


def test_checks_find_what_is_missing():
    text = "rule `no_such_rule` reads `src/aedmp/no_such.py` and `aedmp.no_such`; `results/x.csv`"
    assert named_rules(text) == {"no_such_rule"}
    assert named_source_paths(text) == {"src/aedmp/no_such.py"}
    assert not module_exists("aedmp.no_such") and module_exists("aedmp.models.vaedmp")
    assert {"train_aedmp", "find_glitches", "heldout_aedmp"} <= defined_rules()
    table = "### Paper → code\n\n| a | b | rule |\n|---|---|---|\n| x | y | `t.smk`: `gone` (variants `v`) |\n"
    assert named_rules(table) == {"gone"}
    assert "training-speed-benchmarksbench_trainingpy" in anchors(REPO / "docs/benchmarks.md")


def test_readme_is_short():
    lines = (REPO / "README.md").read_text(encoding="utf-8").count("\n")
    assert lines <= README_MAX_LINES, f"README.md has {lines} lines, more than {README_MAX_LINES}"


def test_docs_pages_the_readme_lists_exist():
    for name in ("studies", "design", "execution", "benchmarks", "api"):
        assert (REPO / "docs" / f"{name}.md").is_file()

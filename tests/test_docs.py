"""The docs' cross-references resolve: README.md and docs/**/*.md.

Checked, so that renaming or moving a file breaks this test until the docs follow:

- every relative markdown link ``[text](target)`` / ``![alt](target)``: the target file exists
  (relative to the page), and a ``#fragment`` names a heading of the target page (GitHub's
  anchor rule);
- every repository path in backticks (inline code spans and fenced blocks): a word starting
  with one of the repository's own top-level folders (``nesp_s2l2/``, ``data_gen/``,
  ``configs/``, ``scripts/``, ``tests/``, ``docs/``, ``.ci/``) names an existing file or
  folder (``*`` globs must match something, ``file.py::name`` is checked for the file,
  ``{a,b}`` for each alternative, ``%d`` as ``*``);
- every dotted library name in backticks (``nesp_s2l2.fields.heads.build_head``): its modules
  exist, and the first name after the last module occurs in that module's source;
- every citation of an interfaces file, in the code's comments and docstrings and in the docs,
  names the repository's own ``docs/interfaces.md`` (the public names, flags, shapes and output
  files), which exists and whose dotted names resolve.

What a user's commands create lies under ``runs/``, ``data/`` and ``results/``, which are not
repository folders, so the rule leaves it out without a list of exceptions (a command that
writes into a repository folder, such as a figure under ``docs/figures/``, names a file that
the repository ships, and is checked).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = sorted([REPO / "README.md", *(REPO / "docs").rglob("*.md")])

#: Top-level folders of the repository whose paths the docs may name.
REPO_FOLDERS = ("nesp_s2l2", "data_gen", "configs", "scripts", "tests", "docs", ".ci")
PACKAGES = ("nesp_s2l2", "data_gen")

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
CODE_SPAN = re.compile(r"(`+)(.+?)\1", re.S)
_FOLDERS = "|".join(re.escape(f) for f in REPO_FOLDERS)
PATH_WORD = re.compile(rf"(?<![\w./-])((?:{_FOLDERS})/(?:[\w.*/%-]|\{{[\w.,-]*\}})*)")
DOTTED = re.compile(rf"(?<![\w./-])((?:{'|'.join(PACKAGES)})(?:\.\w+)+)")


def _prose(text: str) -> str:
    """The page without its fenced code blocks (links and code spans live in prose)."""
    return FENCE.sub("", text)


def _code_spans(text: str) -> list[str]:
    return [m.group(2) for m in CODE_SPAN.finditer(_prose(text))]


def _code(text: str) -> list[str]:
    """Everything in backticks: the inline code spans and the fenced blocks."""
    return _code_spans(text) + [m.group(0) for m in FENCE.finditer(text)]


def github_anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, markup and punctuation dropped, spaces → '-'."""
    text = re.sub(r"[`*_]|\[([^\]]*)\]\([^)]*\)", lambda m: m.group(1) or "", heading)
    text = text.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every heading anchor of a page's text, with GitHub's -1, -2 … suffixes for repeats."""
    seen: dict[str, int] = {}
    out = set()
    for line in _prose(text).splitlines():
        m = re.match(r"#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        base = github_anchor(m.group(1))
        n = seen.get(base, 0)
        out.add(base if n == 0 else f"{base}-{n}")
        seen[base] = n + 1
    return out


def _ids(pages: list[Path]) -> list[str]:
    return [str(p.relative_to(REPO)) for p in pages]


def _read(page: Path) -> str:
    return page.read_text(encoding="utf-8")


def broken_links(text: str, page: Path) -> list[str]:
    """Links of ``text`` (the content of ``page``) whose file or heading does not exist."""
    bad = []
    for target in LINK.findall(_prose(text)):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
            continue
        path_part, _, fragment = target.partition("#")
        dest = (page.parent / path_part).resolve() if path_part else page
        if path_part and not dest.exists():
            bad.append(f"{target}: no file {path_part} next to {page.name}")
        elif fragment and dest.suffix == ".md":
            heads = anchors(text if dest == page else _read(dest))
            if fragment not in heads:
                bad.append(f"{target}: no heading with anchor #{fragment} in {dest.name}")
    return bad


def _expand(word: str) -> list[str]:
    """A path word's paths: ``::name`` dropped, ``{a,b}`` expanded, ``%d`` read as ``*``."""
    word = word.split("::")[0].rstrip(".,;:").replace("%d", "*")
    m = re.search(r"\{([^{}]*)\}", word)
    if not m:
        return [word]
    return [
        p
        for alt in m.group(1).split(",")
        for p in _expand(word[: m.start()] + alt + word[m.end() :])
    ]


def missing_paths(text: str) -> list[str]:
    """Repository paths named in code spans of ``text`` that do not exist."""
    bad = []
    for span in _code(text):
        for path in (p for word in PATH_WORD.findall(span) for p in _expand(word)):
            if "*" in path:
                if not any(REPO.glob(path)):
                    bad.append(f"nothing matches {path}")
            elif not (REPO / path).exists():
                bad.append(f"no {path}")
    return bad


def _module_file(parts: list[str]) -> tuple[Path | None, list[str]]:
    """The deepest existing module of a dotted name, and the names after it."""
    found, rest = None, parts
    for i in range(1, len(parts) + 1):
        base = REPO.joinpath(*parts[:i])
        if (base / "__init__.py").exists():
            found, rest = base / "__init__.py", parts[i:]
        elif base.with_suffix(".py").exists():
            return base.with_suffix(".py"), parts[i:]
        else:
            break
    return found, rest


def missing_names(text: str) -> list[str]:
    """Dotted library names in code spans of ``text`` whose module or first name is missing."""
    bad = []
    for span in _code(text):
        for dotted in DOTTED.findall(span):
            module, rest = _module_file(dotted.split("."))
            if module is None:
                bad.append(f"no module {dotted}")
            elif rest and not re.search(rf"\b{re.escape(rest[0])}\b", _read(module)):
                where = module.relative_to(REPO)
                bad.append(f"{dotted}: {rest[0]!r} is neither a module nor named in {where}")
    return bad


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_relative_links_resolve(page: Path):
    assert broken_links(_read(page), page) == []


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_repository_paths_in_code_spans_exist(page: Path):
    assert missing_paths(_read(page)) == []


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_library_names_in_code_spans_exist(page: Path):
    assert missing_names(_read(page)) == []


def test_the_checks_report_each_kind_of_stale_reference_and_no_user_output():
    """A page in docs/ with a renamed file, a bad anchor, a missing script and glob, a removed
    module and function, next to valid references and the outputs of user commands."""
    page = REPO / "docs" / "probe.md"  # only its folder is used: nothing is written
    text = (
        "# A heading: with, `code` and punctuation\n\n"
        "[ok](conventions.md) [gone](convention.md) [here](#a-heading-with-code-and-punctuation)"
        " [bad anchor](quality.md#no-such-heading) [web](https://example.org/x.md)\n\n"
        "`python scripts/fig6c.py` `scripts/fig6d.py` `configs/data/*.yaml` `configs/nope/*.yaml`"
        " `runs/rf_demo/summary.md` `data/singularity` `results/sweep`"
        " `tests/core/test_core_frames.py::test_x` `tests/core/test_core_{frames,nope}.py`"
        " `tests/assets/psh_envmaps/sponza_64_s%d.exr` `nesp_s2l2.fields.heads.build_head`"
        " `nesp_s2l2.no_such_module.build_head` `nesp_s2l2.frames.no_such_function`\n\n"
        "```bash\npython scripts/only_in_a_fenced_block.py --out results/x\n```\n"
    )
    assert broken_links(text, page) == [
        "convention.md: no file convention.md next to probe.md",
        "quality.md#no-such-heading: no heading with anchor #no-such-heading in quality.md",
    ]
    assert missing_paths(text) == [
        "no scripts/fig6d.py",
        "nothing matches configs/nope/*.yaml",
        "no tests/core/test_core_nope.py",
        "no scripts/only_in_a_fenced_block.py",
    ]
    names = missing_names(text)
    assert len(names) == 2
    assert "'no_such_module'" in names[0] and "'no_such_function'" in names[1]


# ------------------------------------------------------------------ the interfaces page
INTERFACES = REPO / "docs" / "interfaces.md"
#: Folders whose Python files may cite the interfaces page in comments and docstrings.
CODE_FOLDERS = ("nesp_s2l2", "data_gen", "scripts", "tests")
CITATION = re.compile(r"[\w./-]*interfaces\.md", re.I)


def bad_interface_citations(text: str, where: Path) -> list[str]:
    """Citations of an interfaces file in ``text`` (the content of ``where``) that do not name
    the repository's own ``docs/interfaces.md``: in code, the repository path
    ``docs/interfaces.md``; in a markdown page, that path or a relative one to it."""
    bad = []
    for cited in CITATION.findall(text):
        candidates = [REPO / cited]
        if where.suffix == ".md":
            candidates.append(where.parent / cited)
        # compare spelled paths (a case-insensitive file system would accept INTERFACES.md)
        if not any(os.path.normpath(c) == os.path.normpath(INTERFACES) for c in candidates):
            bad.append(f"{where.relative_to(REPO)}: {cited} is not docs/interfaces.md")
    return bad


def _code_files() -> list[Path]:
    files = [p for f in CODE_FOLDERS for p in (REPO / f).rglob("*.py")]
    return sorted(p for p in files if p != Path(__file__).resolve())


def test_every_interfaces_citation_points_to_docs_interfaces_md():
    assert INTERFACES.is_file()
    bad = [b for p in [*_code_files(), *PAGES] for b in bad_interface_citations(_read(p), p)]
    assert bad == []


def test_the_interfaces_page_names_existing_library_names():
    text = _read(INTERFACES)
    dotted = {d for span in _code(text) for d in DOTTED.findall(span)}
    assert len(dotted) >= 20  # the page is the reference of the public names
    assert missing_names(text) == [] and missing_paths(text) == []


def test_the_citation_check_reports_a_file_the_project_does_not_have():
    code = REPO / "nesp_s2l2" / "probe.py"  # only its path is used: nothing is written
    text = "# follows INTERFACES.md and ../shared/INTERFACES.md, docs/interfaces.md\n"
    assert bad_interface_citations(text, code) == [
        "nesp_s2l2/probe.py: INTERFACES.md is not docs/interfaces.md",
        "nesp_s2l2/probe.py: ../shared/INTERFACES.md is not docs/interfaces.md",
    ]
    page = REPO / "docs" / "probe.md"
    assert bad_interface_citations("[i](interfaces.md) `docs/interfaces.md`", page) == []
    assert bad_interface_citations("see INTERFACES.md", page) == [
        "docs/probe.md: INTERFACES.md is not docs/interfaces.md"
    ]

"""The README is a front page: small, linking the pages that hold the detail, with a Layout section
that names every package and no dead relative links."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PACKAGE = ROOT / "src" / "fasteqa"
MAX_BYTES = 12 * 1024
LINKED_PAGES = ("docs/architecture.md", "docs/results.md", "docs/deviations.md")

# [text](target) and ![alt](target); the target ends at whitespace or the closing parenthesis.
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def readme_text() -> str:
    return README.read_text(encoding="utf-8")


def section(text: str, title: str) -> str:
    """The body of the ``## title`` section (up to the next heading of level 1 or 2)."""
    match = re.search(rf"^## {re.escape(title)}\s*$(.*?)(?=^#{{1,2}} |\Z)", text, re.M | re.S)
    assert match, f"README.md has no '## {title}' section"
    return match.group(1)


def packages() -> list[str]:
    """Every package under src/fasteqa/ (a directory with __init__.py), as 'a/b/'."""
    found = sorted(
        init.parent.relative_to(PACKAGE).as_posix() + "/"
        for init in PACKAGE.rglob("__init__.py")
        if init.parent != PACKAGE
    )
    assert found, f"no package found under {PACKAGE}"
    return found


def relative_links(text: str) -> list[str]:
    """Link targets that are paths in the repository (no scheme, not a bare #anchor)."""
    targets = LINK.findall(text)
    return [t for t in targets if not re.match(r"^[a-z][a-z0-9+.-]*:", t, re.I) and not t.startswith("#")]


def github_slug(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    text = re.sub(r"^```.*?^```", "", path.read_text(encoding="utf-8"), flags=re.M | re.S)
    return {github_slug(h) for h in re.findall(r"^#{1,6} (.+?)\s*$", text, re.M)}


def test_readme_is_at_most_12_kb():
    size = len(README.read_bytes())
    assert size <= MAX_BYTES, f"README.md is {size} bytes, over {MAX_BYTES}: move detail into docs/"


@pytest.mark.parametrize("page", LINKED_PAGES)
def test_readme_links_the_detail_pages_and_they_exist(page):
    assert (ROOT / page).is_file(), f"{page} does not exist"
    linked = {t.partition("#")[0] for t in relative_links(readme_text())}
    assert page in linked, f"README.md does not link {page}"


def unnamed(layout: str, names: list[str]) -> list[str]:
    """The package paths of ``names`` that ``layout`` does not name as a path of their own
    ('sim/procedural/' names neither 'procedural/' nor 'sim/')."""
    return [p for p in names if not re.search(r"(?<![\w./-])" + re.escape(p) + r"(?![\w.-])", layout)]


def test_layout_names_every_package():
    missing = unnamed(section(readme_text(), "Layout"), packages())
    assert not missing, (
        "README.md's Layout section does not name these packages under src/fasteqa/ "
        f"(one line each, as 'parent/child/'): {', '.join(missing)}"
    )


def test_a_new_package_without_a_layout_line_is_reported():
    layout = section(readme_text(), "Layout")
    assert unnamed(layout, [*packages(), "perception/new_backend/"]) == ["perception/new_backend/"]
    # a name that is only part of another package's path does not count
    assert unnamed(layout, ["procedural/"]) == ["procedural/"]
    assert unnamed("  sim/procedural/  houses", ["sim/", "sim/procedural/"]) == ["sim/"]


def test_every_relative_link_points_at_an_existing_file():
    text = readme_text()
    links = relative_links(text)
    assert links, "README.md has no relative links"
    broken = []
    for target in links:
        path, _, fragment = target.partition("#")
        file = (ROOT / path).resolve() if path else README
        if not file.exists():
            broken.append(f"{target} (no such file)")
        elif fragment and file.suffix == ".md" and fragment not in anchors(file):
            broken.append(f"{target} (no heading with that anchor)")
    assert not broken, "README.md links to: " + "; ".join(broken)

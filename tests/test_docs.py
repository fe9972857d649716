"""The documentation: the README stays a page, the docs site builds, user docs cite no issues.

The site is built with ``mkdocs build --strict``: a broken link, anchor or API reference fails it.
mkdocs comes with the ``test`` extra, so this runs in CI, never skipped.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def test_readme_is_at_most_300_lines_and_starts_with_the_two_commands() -> None:
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 300, f"README.md has {len(lines)} lines"
    commands = [ln for ln in lines[:20] if ln.startswith("python3 -m venv")]
    assert len(commands) == 2
    assert "ilccf learn configs/experiments/" in commands[0]
    assert commands[1].endswith("pytest")


def test_ci_runs_exactly_the_readme_test_command() -> None:
    lines = README.read_text(encoding="utf-8").splitlines()
    test_command = next(
        ln for ln in lines[:20] if ln.startswith("python3 -m venv") and "pytest" in ln
    )
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert test_command in ci.splitlines()


def test_user_docs_name_no_issue_numbers() -> None:
    pages = [README, *sorted((ROOT / "docs").glob("*.md"))]
    found = [
        f"{page.name}:{n}"
        for page in pages
        for n, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1)
        if re.search(r"\bissues? \d+", line, re.IGNORECASE)
    ]
    assert found == [], f"issue numbers belong in CHANGELOG.md: {found}"


def test_readme_links_point_at_existing_files() -> None:
    text = README.read_text(encoding="utf-8")
    targets = [t.split("#")[0] for t in re.findall(r"\]\(([^)]+)\)", text)]
    missing = [t for t in targets if t and "://" not in t and not (ROOT / t).exists()]
    assert missing == []


@pytest.mark.slow
def test_docs_site_builds_strictly_with_at_least_8_pages(tmp_path: Path) -> None:
    site = tmp_path / "site"
    command = [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(site)]
    done = subprocess.run(
        command,
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={"NO_MKDOCS_2_WARNING": "1", "PATH": "/usr/bin:/bin"},
    )
    assert done.returncode == 0, f"{shlex.join(command)} failed:\n{done.stdout}\n{done.stderr}"
    pages = list(site.glob("**/index.html"))
    assert len(pages) >= 8

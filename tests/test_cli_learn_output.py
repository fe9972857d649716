"""What `ilccf learn` prints and when it refuses to replace a run (issue 25, items 11 and 13).

Short real runs (Case 1 at a 2 ms sample time, conftest.short_experiment); each test checks the
exit code and the text.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app

from .conftest import CONFIGS, short_experiment

runner = CliRunner()


def learn(*args: str) -> tuple[int, str]:
    result = runner.invoke(app, ["learn", *args])
    return result.exit_code, result.output


def renamed(experiment: Path, name: str, folder: Path) -> Path:
    out = folder / f"{name}.toml"
    out.write_text(
        experiment.read_text().replace('name = "case1_fixed_rho025"', f'name = "{name}"')
    )
    return out


@pytest.mark.slow
def test_several_experiments_count_and_end_with_a_summary_table(tmp_path: Path) -> None:
    base = short_experiment(tmp_path, iterations=2)
    a, b = renamed(base, "first", tmp_path), renamed(base, "second", tmp_path)
    code, out = learn(str(a), str(b), "-d", str(tmp_path / "runs"))
    assert code == 0, out
    lines = out.splitlines()
    start = [i for i, ln in enumerate(lines) if ln.startswith(("[1/2] first", "[2/2] second"))]
    assert len(start) == 2, out
    assert start[1] - start[0] < 40  # one experiment's output
    assert re.search(r"first: complete, 3 execution\(s\) in \d+\.\d s; RMS position", out)
    summary = lines.index(next(ln for ln in lines if re.match(r"2 experiments in \d+\.\d s", ln)))
    rows = [ln for ln in lines[summary:] if ln.startswith("│")]
    assert [r.split("│")[1].strip() for r in rows] == ["first", "second"]
    assert all("complete" in r for r in rows)


@pytest.mark.slow
def test_a_long_run_shows_the_executions_a_reader_needs(tmp_path: Path) -> None:
    exp = short_experiment(tmp_path, iterations=8)
    code, out = learn(str(exp), "-o", str(tmp_path / "a.h5"))
    assert code == 0, out
    rows = [ln for ln in out.splitlines() if re.match(r"│\s+\d+ │", ln)]
    # a table too wide for the terminal comes in parts that repeat the exec column
    shown = list(dict.fromkeys(int(r.split("│")[1]) for r in rows))
    assert shown[:3] == [0, 1, 2] and shown[-1] == 8 and len(shown) <= 5, shown
    assert "executions shown (--verbose: all)" in " ".join(out.split())
    assert len(out.splitlines()) < 40
    code, out = learn(str(exp), "-o", str(tmp_path / "a.h5"), "--force", "--verbose")
    assert code == 0, out
    rows = [ln for ln in out.splitlines() if re.match(r"│\s+\d+ │", ln)]
    assert [int(r.split("│")[1]) for r in rows][:9] == list(range(9))  # every execution
    # the bars (kept with --verbose) show each execution's real elapsed time, to 0.1 s
    times = [float(t) for t in re.findall(r"(?:baseline|iteration \d+)\s.*?(\d+\.\d) s", out)]
    assert len(times) == 9 and all(t > 0.0 for t in times), times


@pytest.mark.slow
def test_rerunning_the_same_config_says_so_and_needs_force(tmp_path: Path) -> None:
    exp = short_experiment(tmp_path, iterations=1)
    out = tmp_path / "runs"
    assert learn(str(exp), "-d", str(out))[0] == 0
    code, text = learn(str(exp), "-d", str(out))
    assert code == 2
    line = text.strip().splitlines()[-1]
    assert line == (
        f"error: {out / 'case1_fixed_rho025.h5'}: a run of case1_fixed_rho025 made from the same "
        "config files is already here; pass --force to replace it (to run it again)"
    )
    assert learn(str(exp), "-d", str(out), "--force")[0] == 0


@pytest.mark.slow
def test_an_edited_rule_table_is_named_when_the_run_would_be_replaced(tmp_path: Path) -> None:
    fuzzy = tmp_path / "fuzzy"
    shutil.copytree(CONFIGS / "fuzzy", fuzzy)
    exp = short_experiment(tmp_path, iterations=1)
    text = exp.read_text().replace(
        'kind = "fixed"\nrho = 0.25',
        f'kind = "fuzzy"\nfile = "{fuzzy}/ilccfi_paper.toml"\nuniverses = "file"',
    )
    exp.write_text(text)
    runs = tmp_path / "runs"
    code, out = learn(str(exp), "-d", str(runs))
    assert code == 0, out
    table = fuzzy / "position.txt"
    rules = table.read_text()
    edited = rules.replace("VS              | VL  VL  L", "VS              | VL  L   L", 1)
    assert edited != rules
    table.write_text(edited)
    code, out = learn(str(exp), "-d", str(runs))
    assert code == 2
    line = out.strip().splitlines()[-1]
    assert "a run of case1_fixed_rho025 made from a different config is already here" in line
    assert f"(changed: {table})" in line
    assert "pass --force to replace it, or keep both with --set name=NEW or -o FILE" in line
    code, out = learn(str(exp), "-d", str(runs), "--set", "name=edited_rule")
    assert code == 0 and (runs / "edited_rule.h5").is_file(), out

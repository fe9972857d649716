"""Rule tables (text format, shipped Tables 1-4) and the regulator TOML loader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ilccf_cli.config._fuzzy import load_regulator, load_regulator_config
from ilccf_cli.errors import InputError
from ilccf_cli.fuzzy import (
    DONT_CARE,
    LABELS,
    FixedRegulator,
    IndependentFuzzyRegulator,
    RuleGrid,
    UnifiedFuzzyRegulator,
    UnifiedRules,
    format_grid_text,
    format_unified_text,
    parse_grid_text,
    parse_unified_text,
    uncovered_example,
)

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "fuzzy"

# SPEC.md section 4, rows in the order VS S M L VL.
TABLE_1 = "VL VL L M M · VL L M M S · L M M S S · L M S S S · M S S S VS"
TABLE_2 = "VL L M M M · L L M M S · L M M S S · L M S S S · L M S S VS"
TABLE_3 = "VL L M S VS"


def grid_from_spec(text: str) -> np.ndarray:
    return np.array([[LABELS.index(c) for c in row.split()] for row in text.split("·")])


def read(name: str) -> str:
    return (CONFIGS / name).read_text()


# --- shipped tables --------------------------------------------------------------------------


def test_shipped_position_table_is_table_1() -> None:
    grid = parse_grid_text(read("position.txt"), "position.txt", "position")
    assert grid.inputs == ("eps_p1", "eps_p2")
    np.testing.assert_array_equal(grid.table, grid_from_spec(TABLE_1))


def test_shipped_orientation_table_is_table_2() -> None:
    grid = parse_grid_text(read("orientation.txt"), "orientation.txt", "orientation")
    np.testing.assert_array_equal(grid.table, grid_from_spec(TABLE_2))


def test_shipped_q6_table_is_table_3() -> None:
    grid = parse_grid_text(read("q6.txt"), "q6.txt", "q6")
    assert grid.inputs == ("eps_q6",)
    np.testing.assert_array_equal(grid.table, grid_from_spec(TABLE_3)[0])


def test_shipped_unified_table_is_specs_reading_of_table_4() -> None:
    rules = parse_unified_text(read("unified.txt"), "unified.txt")
    VS, S, M, L, VL = range(5)
    d = DONT_CARE
    expected = [[VL] * 5]
    for label in (L, M, S):
        expected += [[label, label, d, d, d], [d, d, label, label, d], [d, d, d, d, label]]
    expected += [[VS] * 5]
    assert rules.numbers == tuple(range(1, 12))
    np.testing.assert_array_equal(rules.antecedents, expected)
    np.testing.assert_array_equal(rules.consequents, [VS, S, S, S, M, M, M, L, L, L, VL])


# --- grammar ---------------------------------------------------------------------------------


def test_grid_format_round_trip() -> None:
    grid = parse_grid_text(read("position.txt"), "position.txt", "position")
    assert parse_grid_text(format_grid_text(grid), "x", "position") == grid
    q6 = parse_grid_text(read("q6.txt"), "q6.txt", "q6")
    assert parse_grid_text(format_grid_text(q6), "x", "q6") == q6


def test_unified_format_round_trip() -> None:
    rules = parse_unified_text(read("unified.txt"), "unified.txt")
    assert parse_unified_text(format_unified_text(rules), "x") == rules


def test_grid_is_forgiving_about_order_case_commas_and_comments() -> None:
    text = """
    # shuffled rows and columns, lower case, commas, trailing comments
    EPS_P1 \\ eps_p2 | vl, l, m, s, vs   # columns reversed
    vl | vs s s s m
    s  | s m m l vl
    vs | m m l vl vl
    l  | s s s m l
    m  | s s m m l
    """
    grid = parse_grid_text(text, "shuffled.txt", "position")
    np.testing.assert_array_equal(grid.table, grid_from_spec(TABLE_1))


def test_grid_header_may_name_the_inputs_in_the_other_order() -> None:
    expected = parse_grid_text(read("position.txt"), "position.txt", "position")
    transposed = format_grid_text(RuleGrid("position", ("eps_p2", "eps_p1"), expected.table.T))
    assert transposed.startswith("eps_p2 \\ eps_p1")
    assert parse_grid_text(transposed, "t.txt", "position") == expected


def test_unified_header_columns_in_any_order() -> None:
    text = """rule | eps_q6 eps_p1 eps_p2 eps_o1 eps_o2 | rho
    7 | M - - - - | M
    1 | VL VL VL VL VL | vs
    """
    rules = parse_unified_text(text, "u.txt")
    assert rules.numbers == (7, 1)
    np.testing.assert_array_equal(rules.antecedents[0], [-1, -1, -1, -1, 2])


HEADER = "eps_p1 \\ eps_p2 | VS S M L VL"
ROWS = ["VS | VL VL L M M", "S | VL L M M S", "M | L M M S S", "L | L M S S S", "VL | M S S S VS"]


def grid_text(rows: list[str], header: str = HEADER) -> str:
    return "# comment\n" + header + "\n" + "\n".join(rows) + "\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            grid_text(ROWS[:1] + ["S | VL L MM M S"] + ROWS[2:]),
            r"^bad\.txt:4: cell \(row S, column M\): unknown label 'MM'; "
            r"allowed: VS, S, M, L, VL$",
        ),
        (
            grid_text(ROWS[:2] + ["XL | L M M S S"] + ROWS[3:]),
            r"^bad\.txt:5: row label: unknown label 'XL'; allowed: VS, S, M, L, VL$",
        ),
        (
            grid_text(ROWS, header="eps_p1 \\ eps_p2 | VS S M L XL"),
            r"^bad\.txt:2: header column 5: unknown label 'XL'; allowed: VS, S, M, L, VL$",
        ),
        (
            grid_text(ROWS[:3] + ["S | L M S S S"] + ROWS[4:]),
            r"^bad\.txt:6: row label 'S' is duplicated \(first on line 4\)$",
        ),
        (
            grid_text(ROWS, header="eps_p1 \\ eps_p2 | VS S M S VL"),
            r"^bad\.txt:2: header column 4: label 'S' is duplicated$",
        ),
        (
            grid_text(ROWS[:3]),
            r"^bad\.txt: incomplete grid: no row for L, VL \(rows needed: VS, S, M, L, VL\)$",
        ),
        (
            grid_text(ROWS[:1] + ["S | VL L M M"] + ROWS[2:]),
            r"^bad\.txt:4: row S has 4 cells, expected 5 \(columns VS S M L VL\)$",
        ),
        (
            grid_text(ROWS, header="eps_p1 \\ eps_p2 | VS S M L"),
            r"^bad\.txt:2: header has 4 column labels, expected 5 \(missing: VL\)$",
        ),
        (
            grid_text(ROWS, header="eps_o1 \\ eps_o2 | VS S M L VL"),
            r"^bad\.txt:2: header names inputs 'eps_o1 \\ eps_o2'; expected 'eps_p1 \\ eps_p2'",
        ),
        (grid_text(ROWS, header="VS S M L VL"), r"^bad\.txt:2: expected a header like"),
        (grid_text(["VS VL VL L M M"] + ROWS[1:]), r"^bad\.txt:3: expected 'LABEL \| cells'"),
        ("# nothing here\n\n", r"^bad\.txt: no rule table found; expected a header like"),
    ],
)
def test_grid_errors_name_file_line_cell_token_and_allowed(text: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        parse_grid_text(text, "bad.txt", "position")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "eps_q6 | rho\nVS | VL\nS | L\nM | M\nL | S\nVL | XS\n",
            r"^q\.txt:6: cell \(row VL, column rho\): unknown label 'XS'; "
            r"allowed: VS, S, M, L, VL$",
        ),
        (
            "eps_q6 | rho\nVS | VL\nS | L\nM | M\nL | S\n",
            r"^q\.txt: incomplete grid: no row for VL",
        ),
        ("eps_q6 | rho\nVS | VL L\n", r"^q\.txt:2: row VS has 2 cells, expected 1$"),
        ("eps_q6 | VS S M L VL\n", r"^q\.txt:1: expected a header like 'eps_q6 \| rho'"),
    ],
)
def test_q6_table_errors(text: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        parse_grid_text(text, "q.txt", "q6")


UNIFIED_HEADER = "rule | eps_p1 eps_p2 eps_o1 eps_o2 eps_q6 | rho\n"


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            "1 | VL VL VL VL VX | VS\n",
            r"^u\.txt:2: rule 1, column eps_q6: unknown label 'VX'; "
            r"allowed: VS, S, M, L, VL or - \(don't care\)$",
        ),
        (
            "1 | - - - - - | VS\n",
            r"^u\.txt:2: rule 1 names no input \(all five are '-'\); a rule needs at least one",
        ),
        (
            "1 | L L - - - | S\n1 | M M - - - | M\n",
            r"^u\.txt:3: rule number 1 is duplicated \(first on line 2\)$",
        ),
        (
            "1 | L L - - - | S\n2 | L L - - - | M\n",
            r"^u\.txt:3: rule 2 repeats the antecedents of rule 1 \(line 2\)$",
        ),
        ("1 | L L - - | S\n", r"^u\.txt:2: rule 1 has 4 antecedent cells, expected 5"),
        ("x | L L - - - | S\n", r"^u\.txt:2: rule number: found 'x'; expected a positive integer$"),
        (
            "1 | L L - - - | Q\n",
            r"^u\.txt:2: rule 1, column rho: unknown label 'Q'; allowed: VS, S, M, L, VL$",
        ),
        ("1 | L L - - - S\n", r"^u\.txt:2: expected 'N \| five labels \| label' with two '\|'"),
        ("", r"^u\.txt: the rule base has a header but no rules$"),
    ],
)
def test_unified_errors(body: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        parse_unified_text(UNIFIED_HEADER + body, "u.txt")


def test_unified_header_errors() -> None:
    with pytest.raises(InputError, match=r"^u\.txt:1: header input 5: unknown input 'eps_q7'"):
        parse_unified_text("rule | eps_p1 eps_p2 eps_o1 eps_o2 eps_q7 | rho\n", "u.txt")
    with pytest.raises(InputError, match=r"header names 4 inputs, expected 5 \(missing: eps_q6\)"):
        parse_unified_text("rule | eps_p1 eps_p2 eps_o1 eps_o2 | rho\n", "u.txt")
    with pytest.raises(InputError, match=r"header input 'eps_p1' is duplicated"):
        parse_unified_text("rule | eps_p1 eps_p1 eps_o1 eps_o2 eps_q6 | rho\n", "u.txt")


# --- coverage of the unified base ------------------------------------------------------------


def test_paper_unified_base_leaves_inputs_uncovered() -> None:
    rules = parse_unified_text(read("unified.txt"), "unified.txt")
    example = uncovered_example(rules)
    assert example is not None
    np.testing.assert_array_equal(example, [0, 0, 0, 0, 1])  # first in lexicographic order


def test_a_base_covering_every_input_has_no_uncovered_example() -> None:
    # One single-input rule per label of eps_q6 fires everywhere.
    antecedents = np.full((5, 5), DONT_CARE)
    antecedents[:, 4] = np.arange(5)
    rules = UnifiedRules(tuple(range(1, 6)), antecedents, np.arange(5)[::-1].copy())
    assert uncovered_example(rules) is None
    # Removing the rule for M uncovers eps_q6 = max / 2.
    partial = UnifiedRules((1, 2, 4, 5), antecedents[[0, 1, 3, 4]], np.array([4, 3, 1, 0]))
    np.testing.assert_array_equal(uncovered_example(partial), [0, 0, 0, 0, 0.5])


@pytest.mark.slow
def test_uncovered_example_agrees_with_evaluation_on_random_rule_bases() -> None:
    # If any input falls back, the lattice search must find an uncovered point, and the point it
    # returns must fall back.
    rng = np.random.default_rng(7)
    eps = rng.choice([0.0, 0.1, 0.25, 0.4, 0.5, 0.6, 0.75, 0.9, 1.0], size=(3000, 5))
    found = 0
    for _ in range(40):
        n = int(rng.integers(3, 12))
        ante = rng.integers(0, 5, (n, 5))
        ante[rng.uniform(size=(n, 5)) < 0.6] = DONT_CARE
        ante[np.all(ante == DONT_CARE, axis=1), 0] = 0
        if len({tuple(r) for r in ante}) < n:
            continue
        rules = UnifiedRules(tuple(range(1, n + 1)), ante, rng.integers(0, 5, n))
        regulator = UnifiedFuzzyRegulator(rules, universes=np.ones(5))
        example = uncovered_example(rules)
        if regulator.evaluate(eps).fallback.any():
            assert example is not None
        if example is not None:
            found += 1
            assert regulator.evaluate(example[None]).fallback[0]
    assert found > 0


# --- regulator TOML --------------------------------------------------------------------------


def test_load_shipped_configs() -> None:
    ilccfi = load_regulator(CONFIGS / "ilccfi_paper.toml")
    assert isinstance(ilccfi, IndependentFuzzyRegulator)
    assert ilccfi.kind == "fuzzy-independent" and ilccfi.aggregation == "max"
    np.testing.assert_array_equal(ilccfi.universes, [2.5e-5, 1.2e-3, 5.0e-5, 1.2e-3, 3.1e-4])
    assert (ilccfi.rho_min, ilccfi.rho_max) == (0.1, 0.9)
    ilccfu = load_regulator(CONFIGS / "ilccfu_paper.toml")
    assert isinstance(ilccfu, UnifiedFuzzyRegulator) and ilccfu.kind == "fuzzy-unified"
    assert len(ilccfu.rule_names) == 11


def test_load_regulator_records_the_files_it_read() -> None:
    texts: dict[str, str] = {}
    load_regulator(CONFIGS / "ilccfi_paper.toml", texts)
    assert sorted(Path(p).name for p in texts) == [
        "ilccfi_paper.toml",
        "orientation.txt",
        "position.txt",
        "q6.txt",
    ]


def copy_config(tmp_path: Path, name: str, edit: tuple[str, str] | None = None) -> Path:
    for table in ("position.txt", "orientation.txt", "q6.txt", "unified.txt"):
        (tmp_path / table).write_text(read(table))
    text = read(name)
    if edit is not None:
        assert edit[0] in text
        text = text.replace(edit[0], edit[1])
    path = tmp_path / name
    path.write_text(text)
    return path


def test_baseline_universes_and_sum_aggregation(tmp_path: Path) -> None:
    text = read("ilccfi_paper.toml")
    start, end = text.index("[universes]"), text.index("[output]")
    path = tmp_path / "base.toml"
    path.write_text(
        text[:start] + 'universes = "baseline"\n' + text[end:].replace('"max"', '"sum"')
    )
    for table in ("position.txt", "orientation.txt", "q6.txt"):
        (tmp_path / table).write_text(read(table))
    regulator = load_regulator(path)
    assert isinstance(regulator, IndependentFuzzyRegulator)
    assert regulator.universes is None and regulator.aggregation == "sum"
    config, _ = load_regulator_config(path)
    assert config.model_dump()["universes"] == "baseline"


def test_fixed_kind(tmp_path: Path) -> None:
    path = tmp_path / "fixed.toml"
    path.write_text('kind = "fixed"\nrho = 0.25\n')
    regulator = load_regulator(path)
    assert isinstance(regulator, FixedRegulator) and regulator.rho == 0.25


@pytest.mark.parametrize(
    ("name", "edit", "message"),
    [
        (
            "ilccfi_paper.toml",
            ('kind = "fuzzy-independent"', 'kind = "fuzzy"'),
            r"ilccfi_paper\.toml:4: field 'kind': found 'fuzzy'; allowed: 'fixed', "
            r"'fuzzy-independent', 'fuzzy-unified'",
        ),
        (
            "ilccfi_paper.toml",
            ('aggregation = "max"', 'aggregation = "min"'),
            r"ilccfi_paper\.toml:\d+: field 'operators.aggregation': .*'max' or 'sum', found 'min'",
        ),
        (
            "ilccfu_paper.toml",
            ('defuzzifier = "weighted-average"', 'defuzzifier = "centroid"'),
            r"ilccfu_paper\.toml:\d+: field 'operators.defuzzifier'.*found 'centroid'",
        ),
        (
            "ilccfi_paper.toml",
            ("eps_o1 = 5.0e-5", "eps_o1 = -5.0e-5"),
            r"ilccfi_paper\.toml:12: field 'universes.eps_o1': expected greater than 0",
        ),
        (
            "ilccfi_paper.toml",
            ("eps_o1 = 5.0e-5", "eps_01 = 5.0e-5"),
            r"ilccfi_paper\.toml:12: field 'universes.eps_01': unknown key",
        ),
        (
            "ilccfi_paper.toml",
            ("rho_max = 0.9", "rho_max = 0.05"),
            r"field 'output'.*rho_min must be below rho_max",
        ),
        (
            "ilccfi_paper.toml",
            ('q6 = "q6.txt"', 'q6 = "q7.txt"'),
            r"ilccfi_paper\.toml:\d+: field 'tables.q6': .*q7\.txt: rule table not found",
        ),
        (
            "ilccfi_paper.toml",
            ('position = "position.txt"', 'position = "q6.txt"'),
            r"q6\.txt:8: header names inputs 'eps_q6'; expected 'eps_p1 \\ eps_p2' \(either",
        ),
        (
            "ilccfu_paper.toml",
            ('unified = "unified.txt"', 'unified = "position.txt"'),
            r"position\.txt:\d+: expected a header like 'rule \| eps_p1",
        ),
        (
            "ilccfi_paper.toml",
            ("[tables]", "[tables]\nunified = 'unified.txt'"),
            r"field 'tables.unified': unknown key",
        ),
    ],
)
def test_config_errors_name_file_line_and_field(
    tmp_path: Path, name: str, edit: tuple[str, str], message: str
) -> None:
    path = copy_config(tmp_path, name, edit)
    with pytest.raises(InputError, match=message):
        load_regulator(path)


def test_bad_universes_string(tmp_path: Path) -> None:
    text = read("ilccfu_paper.toml")
    start, end = text.index("[universes]"), text.index("# The rule constants")
    path = tmp_path / "u.toml"
    path.write_text(text[:start] + 'universes = "basline"\n' + text[end:])
    with pytest.raises(
        InputError,
        match=r"u\.toml:\d+: field 'universes': .*'baseline'.*"
        r"found 'basline'",
    ):
        load_regulator(path)


def test_missing_kind(tmp_path: Path) -> None:
    path = tmp_path / "k.toml"
    path.write_text("rho = 0.3\n")
    with pytest.raises(InputError, match=r"k\.toml: field 'kind': required key is missing"):
        load_regulator(path)

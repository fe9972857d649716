"""Fuzzy regulation of the convergence parameters (Sections 3.2, 3.3, 4.3, 4.4 of the paper).

- `_membership`: the five uniform triangles VS..VL of inputs and output.
- `_tables`: rule grids (Tables 1-3), the unified rule base (Table 4), their text format.
- `_mamdani`: product / product / max-or-sum / exact centroid inference (ILCCfi).
- `_sugeno`: zero-order Sugeno with weighted average and a ``rho_max`` fallback (ILCCfu).
- `_regulators`: the regulators the learning loop calls (fixed, ILCCfi, ILCCfu).
"""

from ilccf_cli.fuzzy._mamdani import (
    AGGREGATIONS,
    Aggregation,
    MamdaniSystem,
    aggregated_set,
    centroid,
    centroid_on_grid,
    grid_firing,
    label_weights,
)
from ilccf_cli.fuzzy._membership import (
    LABELS,
    active_sets,
    input_memberships,
    output_memberships,
    output_peaks,
)
from ilccf_cli.fuzzy._regulators import (
    FixedRegulator,
    IndependentFuzzyRegulator,
    Regulator,
    RegulatorOutput,
    UnifiedFuzzyRegulator,
    check_universes,
)
from ilccf_cli.fuzzy._sugeno import SugenoSystem, sugeno_firing, weighted_average
from ilccf_cli.fuzzy._tables import (
    DONT_CARE,
    INPUT_NAMES,
    SYSTEMS,
    RuleGrid,
    UnifiedRules,
    format_grid_text,
    format_unified_text,
    parse_grid_text,
    parse_unified_text,
    uncovered_example,
)

__all__ = [
    "AGGREGATIONS",
    "DONT_CARE",
    "INPUT_NAMES",
    "LABELS",
    "SYSTEMS",
    "Aggregation",
    "FixedRegulator",
    "IndependentFuzzyRegulator",
    "MamdaniSystem",
    "Regulator",
    "RegulatorOutput",
    "RuleGrid",
    "SugenoSystem",
    "UnifiedFuzzyRegulator",
    "UnifiedRules",
    "active_sets",
    "aggregated_set",
    "centroid",
    "centroid_on_grid",
    "check_universes",
    "format_grid_text",
    "format_unified_text",
    "grid_firing",
    "input_memberships",
    "label_weights",
    "output_memberships",
    "output_peaks",
    "parse_grid_text",
    "parse_unified_text",
    "sugeno_firing",
    "uncovered_example",
    "weighted_average",
]

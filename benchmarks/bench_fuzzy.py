"""Per-sample cost of the fuzzy regulators, against scikit-fuzzy's control API.

Run:  python benchmarks/bench_fuzzy.py [--samples N] [--skfuzzy-samples M]

Measures, per sample (microseconds):

- ILCCfi (the three Mamdani systems together) and ILCCfu (the unified Sugeno system), one sample
  at a time through ``evaluate_one`` (the online use: one call per 1 ms servo tick) and batched
  through ``evaluate`` on N samples (and, for reference, ``evaluate`` on one-row batches);
- the same inputs through ``skfuzzy.control`` (ControlSystem / ControlSystemSimulation, equivalent
  rules, product AND via ``and_func=np.multiply``, max aggregation, centroid on a discretised
  output universe). Its implication is min (clipping), hard-wired, not the paper's product, and it
  has no Sugeno engine: ILCCfu is compared with a Mamdani system over the same 11 rules, so that
  ratio is about cost only. skfuzzy raises where no rule fires; those samples count as rho_max.

Targets (single sample): ILCCfi <= 20 us, ILCCfu <= 10 us. Needs scikit-fuzzy and networkx.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from ilccf_cli.config._fuzzy import load_regulator
from ilccf_cli.fuzzy import (
    DONT_CARE,
    LABELS,
    IndependentFuzzyRegulator,
    RuleGrid,
    UnifiedFuzzyRegulator,
    aggregated_set,
    grid_firing,
    input_memberships,
    label_weights,
)

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "fuzzy"
TARGETS = {"fuzzy-independent": 20.0, "fuzzy-unified": 10.0}


def best_time(func: Callable[[], object], repeat: int = 5) -> float:
    """Best wall time of ``func()`` over ``repeat`` runs, in seconds."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - start)
    return best


def inputs(n: int, universes: np.ndarray, seed: int = 0) -> np.ndarray:
    """Signed errors with |eps_i| uniform on [0, 1.1 eps_i,max] (some clipped), shape (n, 5)."""
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, 1.1, (n, 5)) * rng.choice([-1.0, 1.0], (n, 5)) * universes


# --- scikit-fuzzy equivalents ----------------------------------------------------------------


def _sk_antecedent(ctrl, fuzz, name: str, u_max: float, points: int):  # type: ignore[no-untyped-def]
    universe = np.linspace(0.0, u_max, points)
    antecedent = ctrl.Antecedent(universe, name)
    q = u_max / 4
    for j, label in enumerate(LABELS):
        antecedent[label] = fuzz.trimf(universe, [j * q - q, j * q, j * q + q])
    return antecedent


def _sk_consequent(ctrl, fuzz, rho_min: float, rho_max: float, points: int):  # type: ignore[no-untyped-def]
    universe = np.linspace(rho_min, rho_max, points)
    consequent = ctrl.Consequent(universe, "rho", defuzzify_method="centroid")
    h = (rho_max - rho_min) / 4
    for j, label in enumerate(LABELS):
        c = rho_min + j * h
        consequent[label] = fuzz.trimf(universe, [c - h, c, c + h])
    return consequent


def sk_grid_system(grid: RuleGrid, universes: np.ndarray, rho: tuple[float, float], points: int):  # type: ignore[no-untyped-def]
    """A skfuzzy ControlSystem equivalent to one ILCCfi grid (product AND, min implication)."""
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    ants = [
        _sk_antecedent(ctrl, fuzz, name, float(u), 101)
        for name, u in zip(grid.inputs, universes, strict=True)
    ]
    out = _sk_consequent(ctrl, fuzz, *rho, points)
    rules = []
    for labels, consequent in zip(grid.antecedents, grid.consequents, strict=True):
        term = ants[0][LABELS[labels[0]]]
        for ant, label in zip(ants[1:], labels[1:], strict=True):
            term = term & ant[LABELS[label]]
        rules.append(ctrl.Rule(term, out[LABELS[consequent]], and_func=np.multiply))
    return ctrl.ControlSystem(rules)


def sk_unified_system(regulator: UnifiedFuzzyRegulator, points: int):  # type: ignore[no-untyped-def]
    """A skfuzzy Mamdani system over the 11 unified rules (cost comparison only)."""
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    names = ("eps_p1", "eps_p2", "eps_o1", "eps_o2", "eps_q6")
    assert regulator.universes is not None
    ants = [
        _sk_antecedent(ctrl, fuzz, n, float(u), 101)
        for n, u in zip(names, regulator.universes, strict=True)
    ]
    out = _sk_consequent(ctrl, fuzz, regulator.rho_min, regulator.rho_max, points)
    rules = []
    for row, consequent in zip(
        regulator.rules.antecedents, regulator.rules.consequents, strict=True
    ):
        terms = [ants[i][LABELS[v]] for i, v in enumerate(row) if v != DONT_CARE]
        term = terms[0]
        for t in terms[1:]:
            term = term & t
        rules.append(ctrl.Rule(term, out[LABELS[consequent]], and_func=np.multiply))
    return ctrl.ControlSystem(rules)


def sk_run_single(system, names: tuple[str, ...], x: np.ndarray, fallback: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Evaluate a skfuzzy system one sample at a time; x shape (N, n_inputs) of |eps|."""
    from skfuzzy import control as ctrl

    sim = ctrl.ControlSystemSimulation(system, cache=False)
    out = np.empty(x.shape[0])
    for n, row in enumerate(x):
        for name, value in zip(names, row, strict=True):
            sim.input[name] = float(value)
        try:
            sim.compute()
            out[n] = sim.output["rho"]
        except Exception:  # skfuzzy raises (ValueError, EmptyMembershipError) if no rule fired
            out[n] = fallback
    return out


def sk_run_batch(system, names: tuple[str, ...], x: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Evaluate a skfuzzy system on arrays (its vectorised mode)."""
    from skfuzzy import control as ctrl

    sim = ctrl.ControlSystemSimulation(system, cache=False)
    for name, column in zip(names, x.T, strict=True):
        sim.input[name] = column
    sim.compute()
    return np.asarray(sim.output["rho"], dtype=float)


def product_implication_on_grid(
    grid: RuleGrid, x: np.ndarray, rho: tuple[float, float], points: int
) -> np.ndarray:
    """skfuzzy's function layer with the paper's product implication: centroid on a grid."""
    import skfuzzy as fuzz

    mu = [input_memberships(x[:, k], 1.0) for k in range(x.shape[1])]
    weights = label_weights(grid_firing(mu), grid.consequents, "max")
    r = np.linspace(*rho, points)
    sets = aggregated_set(r, weights, *rho, "max")
    return np.array([fuzz.defuzz(r, s, "centroid") for s in sets])


# --- timing --------------------------------------------------------------------------------


def time_ours(regulator, eps: np.ndarray) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Per-sample times (us) of our single-sample and batch paths, and their agreement."""
    rows = list(eps)  # one ndarray (5,) per sample, as the online loop has it
    one = regulator.evaluate_one
    m = min(2000, len(rows))
    head = eps[:m]
    return {
        "single": best_time(lambda: [one(e) for e in rows]) / len(rows) * 1e6,
        "batch": best_time(lambda: regulator.evaluate(eps)) / len(rows) * 1e6,
        "batch1": best_time(lambda: [regulator.evaluate(head[k : k + 1]) for k in range(m)], 3)
        / m
        * 1e6,
        "agree": float(
            np.abs(np.array([one(e)[0] for e in rows]) - regulator.evaluate(eps).theta).max()
        ),
    }


def time_skfuzzy(systems, x: np.ndarray, xb: np.ndarray) -> tuple[float, float, np.ndarray]:  # type: ignore[no-untyped-def]
    """Per-sample times (us) through skfuzzy: one at a time on ``x``, as arrays on ``xb``.

    ``systems`` is a list of (ControlSystem, input names, columns of x). Returns the two times and
    the single-sample outputs, shape (len(x), len(systems)).
    """
    outputs: list[np.ndarray] = []

    def single() -> None:
        outputs.clear()
        for system, names, cols in systems:
            outputs.append(sk_run_single(system, names, x[:, cols], 0.9))

    def arrays() -> None:
        for system, names, cols in systems:
            sk_run_batch(system, names, xb[:, cols])

    t_single = best_time(single, repeat=1) / len(x) * 1e6
    t_arrays = best_time(arrays, repeat=1) / len(xb) * 1e6
    return t_single, t_arrays, np.column_stack(outputs)


# --- main ------------------------------------------------------------------------------------


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=20_000, help="samples for our paths")
    parser.add_argument(
        "--skfuzzy-samples", type=int, default=100, help="samples for skfuzzy, one at a time"
    )
    parser.add_argument(
        "--skfuzzy-batch", type=int, default=1000, help="samples for skfuzzy's array mode"
    )
    parser.add_argument("--points", type=int, default=801, help="skfuzzy output universe points")
    args = parser.parse_args()

    ilccfi = load_regulator(CONFIGS / "ilccfi_paper.toml")
    ilccfu = load_regulator(CONFIGS / "ilccfu_paper.toml")
    assert isinstance(ilccfi, IndependentFuzzyRegulator)
    assert isinstance(ilccfu, UnifiedFuzzyRegulator)
    assert ilccfi.universes is not None
    universes = ilccfi.universes
    eps = inputs(args.samples, universes)
    x = np.minimum(np.abs(eps), universes)
    n_sk = min(args.skfuzzy_samples, args.samples)
    n_skb = min(args.skfuzzy_batch, args.samples)
    names5 = ("eps_p1", "eps_p2", "eps_o1", "eps_o2", "eps_q6")

    print(f"numpy {np.__version__}, python {sys.version.split()[0]}")
    print(
        f"our paths: {args.samples} samples; skfuzzy: {n_sk} one at a time, {n_skb} as arrays "
        f"(rows where no rule fires left out); output universe {args.points} points\n"
    )
    header = f"{'regulator':<10} {'path':<44} {'us/sample':>10} {'ratio':>8}"
    print(header)
    print("-" * len(header))
    ours: dict[str, dict[str, float]] = {}
    extra: dict[str, float] = {}
    for name, regulator in (("ILCCfi", ilccfi), ("ILCCfu", ilccfu)):
        t = ours[regulator.kind] = time_ours(regulator, eps)
        print(f"{name:<10} {'evaluate_one (single sample, online)':<44} {t['single']:>10.2f}")
        print(f"{name:<10} {'evaluate, one batch of N':<44} {t['batch']:>10.3f}")
        print(f"{name:<10} {'evaluate, batches of one row':<44} {t['batch1']:>10.1f}")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                if regulator is ilccfi:
                    parts = (
                        (ilccfi.position, [0, 1]),
                        (ilccfi.orientation, [2, 3]),
                        (ilccfi.q6, [4]),
                    )
                    systems = [
                        (sk_grid_system(g, universes[c], (0.1, 0.9), args.points), g.inputs, c)
                        for g, c in parts
                    ]
                else:
                    systems = [(sk_unified_system(ilccfu, args.points), names5, [0, 1, 2, 3, 4])]
                fires = ~regulator.evaluate(eps[:n_skb]).fallback
                t_sk, t_skb, sk_out = time_skfuzzy(systems, x[:n_sk], x[:n_skb][fires])
        except ImportError as exc:
            print(
                f"{name:<10} skfuzzy.control unavailable ({exc}): pip install scikit-fuzzy networkx"
            )
            print()
            continue
        print(
            f"{name:<10} {'skfuzzy.control, one sample at a time':<44} {t_sk:>10.1f} "
            f"{t_sk / t['single']:>7.0f}x"
        )
        print(
            f"{name:<10} {'skfuzzy.control, arrays':<44} {t_skb:>10.1f} {t_skb / t['batch']:>7.0f}x"
        )
        print()
        if regulator is ilccfi:
            mine = ilccfi.evaluate(eps[:n_sk]).theta[:, [0, 2, 4]]
            diff = np.abs(sk_out - mine)
            ref = np.column_stack(
                [
                    product_implication_on_grid(g, x[:n_sk, c] / universes[c], (0.1, 0.9), 20_001)
                    for g, c in parts
                ]
            )
            extra = {
                "mean": float(diff.mean()),
                "max": float(diff.max()),
                "product": float(np.abs(ref - mine).max()),
            }

    print("agreement")
    for kind, t in ours.items():
        print(f"  {kind}: max |evaluate_one - evaluate| = {t['agree']:.1e}")
    if extra:
        print(
            f"  ILCCfi vs skfuzzy.control (min implication): mean |d rho| = {extra['mean']:.4f}"
            f", max {extra['max']:.4f}"
        )
        print(
            "  ILCCfi vs skfuzzy.defuzz centroid of the product-implication set "
            f"(20001-point grid): max |d rho| = {extra['product']:.1e}"
        )
    print("\ntargets (single sample)")
    ok = True
    for kind, target in TARGETS.items():
        single = ours[kind]["single"]
        ok &= single <= target
        verdict = "ok" if single <= target else "MISSED"
        print(f"  {kind}: {single:.2f} us <= {target:.0f} us: {verdict}")
    return 0 if ok else 1


if __name__ == "__main__":
    # One BLAS thread, as the tool runs (see cli/_app.py).
    with threadpool_limits(limits=1, user_api="blas"):
        raise SystemExit(main())

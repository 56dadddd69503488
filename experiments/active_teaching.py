"""Beyond the thesis (7.2): does teaching where the model suggests pay, and can contexts be told?

``active-teaching`` (:func:`run`): Rotate Object and HRC Carry with the scripted
teacher as the user. Each context of the family has three demonstrations: the
first two are what the teacher shows when the context is taught, the third of
every context is the held-out test set. Teaching starts from two contexts and
adds one context (its two demonstrations) at a time, chosen

- by the suggestions (:mod:`learning.active`): the not yet taught context of
  largest coverage variance (default criterion), epistemic variance or predictive
  variance, or the one whose teaching most lowers the epistemic variance summed
  over the family's contexts (``integrated``: the look-ahead, in the schema's metric);
- at random (10 seeds);
- on a fixed grid: the family's table order (table 4.2), a sweep over the context
  values that does not look at the model.

A fourth curve is a bound, not a strategy: the greedy oracle adds the context whose
fit has the lowest held-out error, which no teacher can know in advance.

After every step a GMR model (the chapter-4 settings) is fitted and reproduces
every context from its held-out demonstration's start; the error is the MAE of the
position variables against that demonstration, averaged over all contexts. The
figure of merit is the number of demonstrations needed to reach 1.5 cm.

``context-identification`` (:func:`run_identification`): the six task families;
every demonstration in turn is held out, the identifier is fitted on the others and
identifies it from the first 25, 50 and 100 % of its motion. Novelty: the
identifier of one family scores its own held-out demonstrations against those of
another family with the same task frames (AUROC).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from learning.active import (
    coverage_variance,
    epistemic_variance,
    integrated_variance_reduction,
    predictive_variance,
)
from learning.demonstrator import family, generate
from learning.identification import ContextIdentifier
from learning.preprocessing import prepare
from learning.selection import reproduction_mae

from .chapter4.common import (
    REPRODUCTION,
    SEED,
    gmr_model,
    load_set,
    metric,
    position_columns,
    single_threaded,
    thin,
)

#: the start contexts of every strategy (the same two for all, spread over the space)
STARTS = {"rotate_object": ("R11", "R25"), "hrc_carry": ("H11", "H22")}
#: demonstrations per context: two taught, one held out
PER_CONTEXT, TAUGHT = 3, 2
#: the error to reach (m)
TARGET = 0.015
RANDOM_SEEDS = 10
#: the criteria whose suggestions teach (the first is the default, the checked one)
SUGGESTED = ("coverage", "epistemic", "integrated", "predictive")
#: curve labels of the plot
LABELS = {f"suggested_{c}": f"suggested ({c})" for c in SUGGESTED} | {
    "grid_table_order": "grid (table order)",
    "oracle_greedy": "oracle: greedy on held-out errors (a bound)",
}


def _errors_at(model, data, index, contexts, cols) -> float:
    """The mean over ``contexts`` of the position MAE on each one's held-out demonstration."""
    held = [data.subset(index[c][TAUGHT : TAUGHT + 1]) for c in contexts]
    return float(np.mean([reproduction_mae(model, h, cols) for h in held]))


class _Teacher:
    """Fits the model on a set of taught contexts (cached) and scores it on the held-out set."""

    def __init__(self, name: str, demos: dict[str, list] | None = None):
        fam = family(name)
        self.contexts = list(fam.contexts)
        self.schema = fam.schema
        if demos is None:
            self.data, self.index = load_set(name, self.contexts, PER_CONTEXT)
        else:  # given demonstrations per context (e.g. another cache version's)
            flat = [d for c in self.contexts for d in demos[c][:PER_CONTEXT]]
            self.data = prepare(flat, fam.schema, 200)
            self.index = {
                c: np.arange(PER_CONTEXT * i, PER_CONTEXT * (i + 1))
                for i, c in enumerate(self.contexts)
            }
        self.cols = position_columns(self.data.names)
        self._cache: dict[frozenset, tuple[object, float]] = {}

    def train_set(self, taught: Sequence[str]):
        # In the family's order, not the teaching order: the mixture's initialization
        # depends on the order of the samples, and a taught set must score the same
        # whichever strategy reached it (the fits are cached by the set).
        order = [c for c in self.contexts if c in set(taught)]
        idx = np.concatenate([self.index[c][:TAUGHT] for c in order])
        return thin(self.data.subset(idx))

    def fit(self, taught: Sequence[str]):
        key = frozenset(taught)
        if key not in self._cache:
            model = gmr_model(**REPRODUCTION).fit_set(self.train_set(taught))
            err = _errors_at(model, self.data, self.index, self.contexts, self.cols)
            self._cache[key] = (model, err)
        return self._cache[key]

    def run(self, choose, starts: Sequence[str], n_steps: int) -> list[float]:
        taught = list(starts)
        curve = []
        for step in range(n_steps):
            model, err = self.fit(taught)
            curve.append(err)
            rest = [c for c in self.contexts if c not in taught]
            if not rest or step == n_steps - 1:
                break
            taught.append(choose(model, taught, rest))
        return curve


def _suggested(teacher: _Teacher, criterion: str):
    kappa = {c: teacher.data.kappa[teacher.index[c][0]] for c in teacher.contexts}

    def choose(model, taught, rest):
        cand = np.array([kappa[c] for c in rest])
        if criterion == "integrated":
            every = np.array([kappa[c] for c in teacher.contexts])
            var = integrated_variance_reduction(
                model, teacher.train_set(taught), cand, every, schema=teacher.schema
            )
        elif criterion == "coverage":
            var = coverage_variance(model, teacher.train_set(taught), cand, teacher.schema)
        elif criterion == "epistemic":
            var = epistemic_variance(model, teacher.train_set(taught), cand)
        else:
            var = np.array([predictive_variance(model, k) for k in cand])
        return rest[int(np.argmax(var))]

    return choose


def _random(seed: int):
    rng = np.random.default_rng(seed)
    return lambda model, taught, rest: rest[int(rng.integers(len(rest)))]


def _grid(model, taught, rest):
    return rest[0]


def _oracle(teacher: _Teacher):
    """The bound: the context whose fit scores best on the held-out demonstrations."""
    return lambda model, taught, rest: min(rest, key=lambda c: teacher.fit([*taught, c])[1])


def _saving(n: float, n_random: float) -> float:
    """Fewer demonstrations than random's median, as a fraction (-1: never reached)."""
    if not np.isfinite(n_random) or n_random <= 0:
        return 0.0
    return 1.0 - n / n_random if np.isfinite(n) else -1.0


def demonstrations_to_reach(curve: Sequence[float], target: float = TARGET) -> float:
    """Return the demonstrations taught when ``curve`` first reaches ``target`` (inf: never)."""
    for k, e in enumerate(curve):
        if e <= target:
            return float(TAUGHT * (2 + k))
    return float("inf")


def _count(n: float) -> dict:
    """A demonstrations count as a metric; -1 when the target was never reached."""
    return metric(n if np.isfinite(n) else -1.0, "demonstrations (-1: never)")


def _plot(out_dir: Path, name: str, curves: dict[str, list[float]], randoms: list[list[float]]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    r = np.array(randoms) * 100
    n = TAUGHT * (2 + np.arange(r.shape[1]))
    ax.fill_between(n, np.percentile(r, 10, axis=0), np.percentile(r, 90, axis=0), alpha=0.2)
    ax.plot(n, np.median(r, axis=0), label=f"random (median, 10-90 %, {len(randoms)} seeds)")
    for label, c in curves.items():
        # the oracle is a bound, not a strategy: drawn apart from the strategies
        style = {"color": "0.3", "ls": ":"} if label.startswith("oracle") else {}
        n_c = TAUGHT * (2 + np.arange(len(c)))
        ax.plot(n_c, np.array(c) * 100, marker="o", ms=4, label=label, **style)
    ax.axhline(TARGET * 100, color="k", lw=0.8, ls="--", label=f"{TARGET * 100:.1f} cm")
    ax.set_xlabel("demonstrations")
    ax.set_ylabel("held-out position MAE (cm)")
    ax.set_title(name)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out_dir / f"active_teaching_{name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


@single_threaded
def run(out_dir: Path, quick: bool = False, demos: dict | None = None) -> dict:
    """Learning curves of suggested, random and grid teaching (``active-teaching``).

    Args:
        out_dir: where the plots go.
        quick: HRC Carry only, 2 random seeds.
        demos: ``{family: {context: [Demonstration]}}`` instead of the scripted
            demonstrator's cache.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    families = ("hrc_carry",) if quick else ("rotate_object", "hrc_carry")
    seeds = 2 if quick else RANDOM_SEEDS
    metrics: dict = {}
    checks: dict = {}
    for name in families:
        teacher = _Teacher(name, None if demos is None else demos[name])
        n_steps = len(teacher.contexts) - 1
        strategies = {f"suggested_{c}": _suggested(teacher, c) for c in SUGGESTED}
        strategies |= {"grid_table_order": _grid, "oracle_greedy": _oracle(teacher)}
        curves = {k: teacher.run(f, STARTS[name], n_steps) for k, f in strategies.items()}
        randoms = [teacher.run(_random(s), STARTS[name], n_steps) for s in range(seeds)]
        _plot(out_dir, name, {LABELS.get(k, k): c for k, c in curves.items()}, randoms)
        n_random = float(np.median([demonstrations_to_reach(c) for c in randoms]))
        for key, c in curves.items():
            metrics[f"{name}/{key}/demos_to_1.5cm"] = _count(demonstrations_to_reach(c))
            metrics[f"{name}/{key}/final_mae"] = metric(c[-1], "m")
            for k, e in enumerate(c):
                metrics[f"{name}/{key}/mae_at_{TAUGHT * (2 + k)}"] = metric(e, "m")
            if key != "grid_table_order":
                saving = _saving(demonstrations_to_reach(c), n_random)
                metrics[f"{name}/{key}/saving_vs_random"] = metric(saving, "fraction")
        metrics[f"{name}/random/demos_to_1.5cm_median"] = _count(n_random)
        for k, e in enumerate(np.median(np.array(randoms), axis=0)):
            metrics[f"{name}/random/mae_at_{TAUGHT * (2 + k)}_median"] = metric(e, "m")
        n_sugg = demonstrations_to_reach(curves["suggested_coverage"])
        saving = metrics[f"{name}/suggested_coverage/saving_vs_random"]["value"]
        checks[f"{name}: suggestions reach 1.5 cm with >= 30 % fewer demonstrations"] = bool(
            np.isfinite(n_sugg) and saving >= 0.3
        )
    return {"metrics": metrics, "checks": checks}


# -- context identification ----------------------------------------------------------------
#: families whose demonstrations share task frames (novelty: one against the next)
NOVELTY_PAIRS = (
    ("rotate_object", "hrc_carry"),
    ("hrc_carry", "assembly"),
    ("assembly", "rotate_object"),
    ("rotate_panel", "wipe_whiteboard"),
    ("wipe_whiteboard", "place_object"),
    ("place_object", "rotate_panel"),
)
FRACTIONS = (0.25, 0.5, 1.0)


def _auroc(negatives: Sequence[float], positives: Sequence[float]) -> float:
    from sklearn.metrics import roc_auc_score

    y = np.r_[np.zeros(len(negatives)), np.ones(len(positives))]
    return float(roc_auc_score(y, np.r_[negatives, positives]))


@single_threaded
def run_identification(out_dir: Path, quick: bool = False, demos: dict | None = None) -> dict:
    """Categorical accuracy, real-variable RMSE and novelty AUROC (``context-identification``).

    Args:
        out_dir: output folder (no plots).
        quick: the three dual-arm families only.
        demos: ``{family: {context: [Demonstration]}}`` instead of the scripted
            demonstrator's cache.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = ("rotate_object", "hrc_carry", "assembly") if quick else tuple(dict(NOVELTY_PAIRS))
    n_per = {"rotate_object": 3, "hrc_carry": 3, "assembly": 3}
    given, demos, sets = demos, {}, {}
    for name in names:
        n = n_per.get(name, 2)
        by_ctx = generate(name, None, n=n, seed=SEED) if given is None else given[name]
        demos[name] = [d for ds in by_ctx.values() for d in ds[:n]]
        sets[name] = prepare(demos[name], family(name).schema, 100)
    hits: dict[float, list[bool]] = {f: [] for f in FRACTIONS}
    sq: dict[tuple[str, float], list[float]] = {}
    own: dict[str, list[float]] = {n: [] for n in names}
    per_family: dict[tuple[str, float], list[bool]] = {}
    for name in names:
        schema = family(name).schema
        data = sets[name]
        for i, demo in enumerate(demos[name]):
            rest = np.setdiff1d(np.arange(data.n_demos), [i])
            ident = ContextIdentifier().fit(data.subset(rest), schema)
            for f in FRACTIONS:
                res = ident.identify_demonstration(demo, f)
                for v in schema.variables:
                    if v.kind == "categorical":
                        ok = res.context[v.name] == demo.context[v.name]
                        hits[f].append(ok)
                        per_family.setdefault((name, f), []).append(ok)
                    else:
                        err = res.real[v.name].mean - float(demo.context[v.name])
                        sq.setdefault((f"{name}/{v.name} ({v.unit})", f), []).append(err**2)
                if f == 1.0:
                    own[name].append(res.novelty)
    metrics: dict = {}
    for f in FRACTIONS:
        metrics[f"categorical_accuracy@{int(f * 100)}%"] = metric(np.mean(hits[f]), "fraction")
        for (name, ff), v in per_family.items():
            if ff == f:
                metrics[f"{name}/categorical_accuracy@{int(f * 100)}%"] = metric(
                    np.mean(v), "fraction"
                )
    for (var, f), v in sq.items():
        unit = var.split("(")[1][:-1]
        metrics[f"{var.split(' ')[0]}/rmse@{int(f * 100)}%"] = metric(np.sqrt(np.mean(v)), unit)
    aurocs = []
    for a, b in NOVELTY_PAIRS:
        if a not in names or b not in names:
            continue
        ident = ContextIdentifier().fit(sets[a], family(a).schema)
        others = [ident.identify_demonstration(d).novelty for d in demos[b]]
        auc = _auroc(own[a], others)
        aurocs.append(auc)
        metrics[f"novelty_auroc/{a}_vs_{b}"] = metric(auc, "")
    metrics["novelty_auroc/min"] = metric(min(aurocs), "")
    widths = [np.sqrt(np.mean(v)) for (var, f), v in sq.items() if "width" in var and f == 0.5]
    checks = {
        "categorical accuracy >= 90 % at 50 % of the motion": bool(np.mean(hits[0.5]) >= 0.9),
        "width RMSE <= 2 cm at 50 % of the motion": bool(widths and max(widths) <= 0.02),
        "novelty AUROC >= 0.9 for every pair of families": bool(min(aurocs) >= 0.9),
    }
    return {"metrics": metrics, "checks": checks}

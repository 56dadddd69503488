"""Beyond the thesis (7.2): does teaching where the model suggests pay, and can contexts be told?

``active-teaching`` (:func:`run`): Rotate Object and HRC Carry with the scripted
teacher as the user, in two designs. Both start from the same two contexts and hold
out the same demonstration of every table context (the third one, never taught).

The **table design** (``{family}/table/…``): the candidates are the family's table
contexts, each taught once with two demonstrations, so a step adds two. Contexts are
chosen

- by the suggestions (:mod:`learning.active`): the not yet taught context of
  largest coverage variance (default criterion), epistemic variance or predictive
  variance, or the one whose teaching most lowers the epistemic variance summed
  over the family's contexts (``integrated``: the look-ahead, in the schema's metric);
- at random (a random order of the table, 10 seeds);
- on a fixed grid: the family's table order (table 4.2), a sweep over the context
  values that does not look at the model.

The **pool design** (``{family}/pool/…``), the issue's "one context at a time": the
candidates are the grid over the context space (:func:`pool_contexts`: real
variables on a grid within the table's range, categories enumerated; Rotate Object
has 18: widths 0.30, 0.40 and 0.50 m x direction x arms; HRC Carry's 6 are its
table), one demonstration per step, and a context may be chosen again (a second
demonstration of a context is a teaching act too). Every
pool context has :data:`POOL_PER_CELL` teaching demonstrations, taken in order, so
all strategies get the same ``k``-th demonstration of a context; a context whose
demonstrations are used up is no longer a candidate. Chosen by the suggestions
(the argmax of the criterion over the pool, the first of equal values), at random
(independent uniform draws from the pool, 10 seeds: the passive learner shown
random situations) or by a fixed sweep over the pool (every category combination at
each real value in turn, then again).

A last curve is a bound, not a strategy: the greedy oracle adds the context whose
fit has the lowest held-out error, which no teacher can know in advance (in the
pool design only for HRC Carry: it refits every candidate at every step).

After every step a GMR model (the chapter-4 settings) is fitted and reproduces
every context from its held-out demonstration's start; the error is the MAE of the
position variables against that demonstration, averaged over the table contexts
(the pool design also reports it averaged over every pool context, ``mae_pool``;
a taught set on which the mixture cannot be fitted keeps the last model that was
fitted, and ``failed_fits`` counts such sets).
The criteria see only the model and the taught demonstrations. The figure of merit
is the number of demonstrations needed to reach 1.5 cm.

``context-identification`` (:func:`run_identification`): the six task families;
every demonstration in turn is held out, the identifier is fitted on the others and
identifies it from the first 25, 50 and 100 % of its motion. Novelty: the
identifier of one family scores its own held-out demonstrations against those of
another family with the same task frames (AUROC).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from learning.active import (
    context_grid,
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
#: the criteria the pool design teaches with (the first is the checked one)
POOL_SUGGESTED = ("coverage", "epistemic")
#: curve labels of the plot
LABELS = {f"suggested_{c}": f"suggested ({c})" for c in SUGGESTED} | {
    "grid_table_order": "grid (table order)",
    "grid_sweep": "grid (sweep over the pool)",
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


def demonstrations_to_reach(
    curve: Sequence[float], target: float = TARGET, start: int = 2 * TAUGHT, step: int = TAUGHT
) -> float:
    """Return the demonstrations taught when ``curve`` first reaches ``target`` (inf: never).

    Args:
        curve: the error after each step (m), the first one at the start.
        target: the error to reach (m).
        start: demonstrations at the first point (the table design: two contexts of two).
        step: demonstrations each step adds (the table design: two; the pool design: one).
    """
    for k, e in enumerate(curve):
        if e <= target:
            return float(start + step * k)
    return float("inf")


def _count(n: float) -> dict:
    """A demonstrations count as a metric; -1 when the target was never reached."""
    return metric(n if np.isfinite(n) else -1.0, "demonstrations (-1: never)")


def _plot(
    out_dir: Path,
    name: str,
    curves: dict[str, list[float]],
    randoms: list[list[float]],
    start: int = 2 * TAUGHT,
    step: int = TAUGHT,
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    r = np.array(randoms) * 100
    n = start + step * np.arange(r.shape[1])
    ax.fill_between(n, np.percentile(r, 10, axis=0), np.percentile(r, 90, axis=0), alpha=0.2)
    ax.plot(n, np.median(r, axis=0), label=f"random (median, 10-90 %, {len(randoms)} seeds)")
    for label, c in curves.items():
        # the oracle is a bound, not a strategy: drawn apart from the strategies
        style = {"color": "0.3", "ls": ":"} if label.startswith("oracle") else {}
        n_c = start + step * np.arange(len(c))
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

    Both designs for every family: ``{family}/table/…`` (two demonstrations of a
    table context per step) and ``{family}/pool/…`` (one demonstration of a grid
    context per step). ``plots`` names the figures.

    Args:
        out_dir: where the plots go.
        quick: HRC Carry only, 2 random seeds, no oracle in the pool design.
        demos: ``{family: {context: [Demonstration]}}`` instead of the scripted
            demonstrator's cache (the pool design needs every pool context).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    families = ("hrc_carry",) if quick else ("rotate_object", "hrc_carry")
    seeds = 2 if quick else RANDOM_SEEDS
    metrics: dict = {}
    checks: dict = {}
    plots: dict = {}
    for name in families:
        given = None if demos is None else demos[name]
        table, plots[f"{name}/table"] = _run_table(name, out_dir, seeds, given)
        # the greedy oracle refits every candidate at every step: HRC's 6 only
        pool, plots[f"{name}/pool"] = _run_pool(
            name, out_dir, seeds, given, oracle=not quick and name == "hrc_carry"
        )
        metrics |= table | pool
        for design in ("table", "pool"):
            saving = metrics[f"{name}/{design}/suggested_coverage/saving_vs_random"]["value"]
            n = metrics[f"{name}/{design}/suggested_coverage/demos_to_1.5cm"]["value"]
            check = f"{name} ({design} design): suggestions reach 1.5 cm with >= 30 % fewer"
            checks[check + " demonstrations than random"] = bool(n > 0 and saving >= 0.3)
    return {"metrics": metrics, "checks": checks, "plots": plots}


def _run_table(name: str, out_dir: Path, seeds: int, demos: dict | None) -> tuple[dict, str]:
    """The table design of one family: metrics under ``{name}/table/…`` and the plot's path."""
    teacher = _Teacher(name, demos)
    n_steps = len(teacher.contexts) - 1
    strategies = {f"suggested_{c}": _suggested(teacher, c) for c in SUGGESTED}
    strategies |= {"grid_table_order": _grid, "oracle_greedy": _oracle(teacher)}
    curves = {k: teacher.run(f, STARTS[name], n_steps) for k, f in strategies.items()}
    randoms = [teacher.run(_random(s), STARTS[name], n_steps) for s in range(seeds)]
    labels = {LABELS.get(k, k): c for k, c in curves.items()}
    path = _plot(out_dir, f"{name}_table", labels, randoms)
    n_random = float(np.median([demonstrations_to_reach(c) for c in randoms]))
    pre = f"{name}/table"
    metrics: dict = {}
    for key, c in curves.items():
        metrics[f"{pre}/{key}/demos_to_1.5cm"] = _count(demonstrations_to_reach(c))
        metrics[f"{pre}/{key}/final_mae"] = metric(c[-1], "m")
        for k, e in enumerate(c):
            metrics[f"{pre}/{key}/mae_at_{TAUGHT * (2 + k)}"] = metric(e, "m")
        if key != "grid_table_order":
            saving = _saving(demonstrations_to_reach(c), n_random)
            metrics[f"{pre}/{key}/saving_vs_random"] = metric(saving, "fraction")
    metrics[f"{pre}/random/demos_to_1.5cm_median"] = _count(n_random)
    for k, e in enumerate(np.median(np.array(randoms), axis=0)):
        metrics[f"{pre}/random/mae_at_{TAUGHT * (2 + k)}_median"] = metric(e, "m")
    return metrics, str(path)


# -- the pool design: one demonstration per step, from the grid over the context space -----
#: teaching demonstrations drawn per candidate context (all strategies take the k-th in turn)
POOL_PER_CELL = 4
#: the index of every context's held-out demonstration (the table design's held-out one)
HELD = TAUGHT
#: demonstrations each pool-design curve runs to
POOL_BUDGET = {"rotate_object": 36, "hrc_carry": 14}
#: values per real variable on the pool's grid (three: what the demonstrations cost allows)
POOL_GRID = 3


def _teaching_indices(n: int = POOL_PER_CELL) -> list[int]:
    """The demonstration indices a context teaches with, in order (the held-out one skipped)."""
    return [i for i in range(n + 1) if i != HELD][:n]


def pool_contexts(name: str) -> dict[str, dict]:
    """Return the grid over the family's context space, as ``{id: values}``.

    Real variables take :data:`POOL_GRID` equally spaced values between the table's
    smallest and largest (the schema's range is wider than the simulated objects: the
    demonstrator picks the nearest object body, so a width beyond them would be
    demonstrated with the wrong one); categories are enumerated. A cell that is a
    table context keeps its id.
    """
    fam = family(name)
    table = {cid: fam.schema.validate(v) for cid, v in fam.contexts.items()}
    axes: dict[str, list[float]] = {}
    for v in fam.schema.variables:
        if v.kind == "real":
            values = [float(c[v.name]) for c in table.values()]
            grid = np.linspace(min(values), max(values), POOL_GRID)
            axes[v.name] = [round(float(x), 9) for x in grid]
    _, combos = context_grid(fam.schema, 2)
    cells: dict[str, dict] = {}
    for reals in itertools.product(*axes.values()):
        for combo in combos:
            values = fam.schema.validate({**dict(zip(axes, reals, strict=True)), **combo})
            same = [cid for cid, c in table.items() if c == values]
            cid = (
                same[0]
                if same
                else "-".join(
                    f"{values[v.name]:.2f}" if v.kind == "real" else str(values[v.name])
                    for v in fam.schema.variables
                )
            )
            cells[cid] = values
    return cells


def pool_demonstrations(name: str, n: int = POOL_PER_CELL + 1) -> dict[str, list]:
    """Return ``n`` demonstrations of every pool context (scripted teacher, cached).

    Table contexts come from :func:`learning.demonstrator.generate`; the others are
    performed by the same demonstrator on the family extended by those contexts and
    stored in the family's cache folder under their ids (demonstration ``i`` still
    depends only on the seed, the family, the context and ``i``).
    """
    from learning.demonstrator.cache import load_cached, store
    from learning.demonstrator.runner import Demonstrator, context_seed

    cells = pool_contexts(name)
    fam = family(name)
    out = generate(name, [c for c in cells if c in fam.contexts], n=n, seed=SEED)
    extra = {c: v for c, v in cells.items() if c not in fam.contexts}
    dem = None
    for cid in extra:
        have = load_cached(name, cid, SEED)
        if len(have) < n:
            if dem is None:
                fam.contexts = {**fam.contexts, **extra}  # this instance only
                dem = Demonstrator(fam)
            for i in range(len(have), n):
                have.append(dem.perform(cid, context_seed(SEED, name, cid, i)).demo)
            store(name, cid, SEED, have)
        out[cid] = have[:n]
    return {c: out[c] for c in cells}


class _PoolTeacher:
    """The pool design: one demonstration per step, any context of the grid, again allowed.

    A taught set is a count per pool context: ``n`` taught demonstrations of a context
    are its first ``n`` teaching demonstrations, so every strategy that chooses a
    context for the ``k``-th time gets the same ``k``-th demonstration. The held-out
    set is the table design's: one demonstration per table context, never taught.
    """

    def __init__(self, name: str, demos: dict[str, list] | None = None):
        fam = family(name)
        self.schema = fam.schema
        self.cells = pool_contexts(name)
        self.ids = list(self.cells)
        self.table = [c for c in self.ids if c in fam.contexts]
        by_ctx = pool_demonstrations(name) if demos is None else demos
        n = POOL_PER_CELL + 1
        flat = [d for c in self.ids for d in by_ctx[c][:n]]
        self.data = prepare(flat, fam.schema, 200)
        self.index = {c: np.arange(n * i, n * (i + 1)) for i, c in enumerate(self.ids)}
        self.kappa = self.schema.encode_many([self.cells[c] for c in self.ids])
        self.cols = position_columns(self.data.names)
        self._cache: dict[tuple[int, ...], tuple[object, float, float]] = {}
        #: the taught sets whose fit failed
        self.failed: set[tuple[int, ...]] = set()

    def _held(self, c: str):
        return self.data.subset(self.index[c][HELD : HELD + 1])

    def train_set(self, counts: Sequence[int]):
        # in pool order, whatever the teaching order (the fits are cached by the counts)
        teach = _teaching_indices()
        pairs = zip(self.ids, counts, strict=True)
        idx = [self.index[c][teach[k]] for c, n in pairs for k in range(n)]
        return thin(self.data.subset(np.array(idx)))

    def fit(self, counts: Sequence[int]):
        """Return the model, its held-out error (table contexts) and its pool error."""
        key = tuple(int(n) for n in counts)
        if key not in self._cache:
            model = gmr_model(**REPRODUCTION).fit_set(self.train_set(key))
            errs = {c: reproduction_mae(model, self._held(c), self.cols) for c in self.ids}
            table = float(np.mean([errs[c] for c in self.table]))
            self._cache[key] = (model, table, float(np.mean(list(errs.values()))))
        return self._cache[key]

    def run(self, choose, starts: Sequence[str], budget: int) -> tuple[list[float], list[float]]:
        """Teach from ``starts`` to ``budget`` demonstrations; the two error curves (m)."""
        counts = np.zeros(len(self.ids), dtype=int)
        for c in starts:
            counts[self.ids.index(c)] += 1
        curve, pool = [], []
        while True:
            try:
                model, err, err_pool = self.fit(counts)
            except np.linalg.LinAlgError:
                # The mixture's fit failed on this taught set (its goal regression is
                # singular); a teacher keeps the model of the last fit that succeeded.
                self.failed.add(tuple(int(n) for n in counts))
            curve.append(err)
            pool.append(err_pool)
            free = np.flatnonzero(counts < POOL_PER_CELL)
            if counts.sum() >= budget or not len(free):
                return curve, pool
            counts[choose(model, counts, free)] += 1


def _pool_suggested(teacher: _PoolTeacher, criterion: str):
    """The pool context of largest criterion value (the first of equal ones)."""

    def choose(model, counts, free):
        data = teacher.train_set(counts)
        cand = teacher.kappa[free]
        if criterion == "coverage":
            var = coverage_variance(model, data, cand, teacher.schema)
        elif criterion == "epistemic":
            var = epistemic_variance(model, data, cand)
        else:
            var = np.array([predictive_variance(model, k) for k in cand])
        return int(free[int(np.argmax(var))])

    return choose


def _pool_random(seed: int):
    """Uniform draws from the pool (independent, with replacement)."""
    rng = np.random.default_rng(seed)
    return lambda model, counts, free: int(free[int(rng.integers(len(free)))])


def _pool_sweep(model, counts, free):
    """The fixed sweep: the pool in its order (each real value, every category), then again."""
    least = counts[free].min()
    return int(free[np.flatnonzero(counts[free] == least)[0]])


def _pool_oracle(teacher: _PoolTeacher):
    """The bound: the pool context whose next demonstration lowers the held-out error most."""

    def choose(model, counts, free):
        def err(i):
            c = counts.copy()
            c[i] += 1
            return teacher.fit(c)[1]

        return int(min(free, key=err))

    return choose


def _run_pool(
    name: str, out_dir: Path, seeds: int, demos: dict | None, oracle: bool
) -> tuple[dict, str]:
    """The pool design of one family: metrics under ``{name}/pool/…`` and the plot's path."""
    teacher = _PoolTeacher(name, None if demos is None else demos[name])
    budget = POOL_BUDGET[name]
    starts = STARTS[name]
    strategies = {f"suggested_{c}": _pool_suggested(teacher, c) for c in POOL_SUGGESTED}
    strategies["grid_sweep"] = _pool_sweep
    if oracle:
        strategies["oracle_greedy"] = _pool_oracle(teacher)
    runs = {k: teacher.run(f, starts, budget) for k, f in strategies.items()}
    randoms = [teacher.run(_pool_random(s), starts, budget) for s in range(seeds)]
    curves = {k: r[0] for k, r in runs.items()}
    labels = {k: LABELS.get(k, k.replace("_", " ")) for k in curves}
    path = _plot(
        out_dir,
        f"{name}_pool",
        {labels[k]: c for k, c in curves.items()},
        [r[0] for r in randoms],
        start=len(starts),
        step=1,
    )
    pre = f"{name}/pool"
    rand_n = [demonstrations_to_reach(r[0], start=len(starts), step=1) for r in randoms]
    n_random = float(np.median(rand_n))
    metrics: dict = {f"{pre}/candidates": metric(len(teacher.ids), "contexts")}
    metrics[f"{pre}/failed_fits"] = metric(len(teacher.failed), "taught sets")
    for key, (c, pool) in runs.items():
        n = demonstrations_to_reach(c, start=len(starts), step=1)
        metrics[f"{pre}/{key}/demos_to_1.5cm"] = _count(n)
        metrics[f"{pre}/{key}/final_mae"] = metric(c[-1], "m")
        metrics[f"{pre}/{key}/final_mae_pool"] = metric(pool[-1], "m")
        for k, (e, ep) in enumerate(zip(c, pool, strict=True)):
            metrics[f"{pre}/{key}/mae_at_{len(starts) + k}"] = metric(e, "m")
            metrics[f"{pre}/{key}/mae_pool_at_{len(starts) + k}"] = metric(ep, "m")
        metrics[f"{pre}/{key}/saving_vs_random"] = metric(_saving(n, n_random), "fraction")
    metrics[f"{pre}/random/demos_to_1.5cm_median"] = _count(n_random)
    metrics[f"{pre}/random/demos_to_1.5cm_per_seed"] = {
        "value": [x if np.isfinite(x) else -1.0 for x in rand_n],
        "unit": "demonstrations (-1: never)",
    }
    for k, e in enumerate(np.median(np.array([r[0] for r in randoms]), axis=0)):
        metrics[f"{pre}/random/mae_at_{len(starts) + k}_median"] = metric(e, "m")
    for k, e in enumerate(np.median(np.array([r[1] for r in randoms]), axis=0)):
        metrics[f"{pre}/random/mae_pool_at_{len(starts) + k}_median"] = metric(e, "m")
    return metrics, str(path)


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

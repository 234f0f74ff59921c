"""Normalised scores of a suite and their aggregates (IQM, stratified bootstrap, performance profiles).

Per condition ``c`` and episode ``i`` of a controller, on the Wk-weighted RMS body
acceleration ``x`` (ISO 2631-1; :mod:`hyperloop_env.metrics.criteria`)::

    score = (P_c − x_i) / (P_c − B_c)

with ``P_c`` the zero controller's (passive) mean over the condition's seeds and ``B_c``
the lowest mean among the references (the strong controllers of the references issue:
tuned LQR, LQG, preview LQR, MPC) that ended no episode early in ``c``; ``P_c`` is over the
zero controller's whole episodes only (passive leaves the gap range on some rough tracks).
A condition where every zero episode or every reference ended early is not scored. The
anchors come from the same seeds as the scores and are not resampled, and the best
reference is picked on them: its interval is optimistic, and the zero's mean is 0 by
construction (less its early ends, which score as failures). So 0 is passive, 1 the best reference in that condition, above 1 better
than every reference, below 0 worse than passive. An episode that ends early (contact,
travel, gap range, pitch or a non-finite state) scores :data:`FAILURE_SCORE`, whatever its
acceleration: a truncated episode's Wk covers less track and would flatter it. Scores
below :data:`FAILURE_SCORE` are clipped to it, so that one wild episode counts as one
failure and not as an arbitrary weight in a mean.

A condition in which passive barely moves (:data:`MIN_ZERO_WK_M_S2`: the flat track, the
noise floor) or the references are no better than passive (``P_c − B_c`` not
above :data:`MIN_SPAN` of ``P_c``) cannot be scored: its span would divide by ~0, and the
condition is left out of the aggregates with the reason recorded.

Aggregates follow Agarwal et al., *Deep RL at the edge of the statistical precipice*
(NeurIPS 2021), through their library ``rliable``: the interquartile mean over all
(condition, seed) scores with 95 % stratified-bootstrap confidence intervals (seeds
resampled within each condition), the mean, the median of the per-condition mean scores
(rliable's ``aggregate_median``), the optimality gap (mean shortfall below 1), and the
performance profile (the fraction of episodes scoring above each threshold τ).

**Training runs.** A method evaluated as several training runs (``runs``: ``{method: [the
table's controller label of each run]}``) is aggregated as rliable does for runs: each run's
scores form one row of a runs x tasks matrix whose tasks are the (condition, seed) pairs
(:func:`run_matrices`), and the stratified bootstrap resamples the runs within each task
(:func:`aggregate_runs`, :func:`run_profiles`): its intervals say how the aggregate would
move with other training runs on the same evaluation episodes. The point estimates are the
same functions of the same scores as a single run's (IQM, mean and optimality gap over all
scores, median over the per-condition means), so one run gives the single-run row's numbers.
:func:`per_run_aggregates` gives each run's own point estimates (the spread between runs), and
:func:`improvement_probabilities` rliable's probability of improvement of a method over each
other row, P(X > Y) averaged over the tasks, with its bootstrap CI over both rows' runs. A
classical controller (deterministic given the seed) is one run.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["FAILURE_SCORE", "MIN_SPAN", "score_table", "aggregate", "performance_profiles", "AGGREGATES",
           "score_matrices", "condition_means", "run_matrices", "aggregate_runs", "per_run_aggregates", "spread",
           "run_profiles", "probability_of_improvement", "improvement_probabilities"]

#: the score of an episode that ended early, and the floor of every score
FAILURE_SCORE = -1.0
#: the references must beat the zero controller by at least this fraction of its Wk for a condition to be scored
MIN_SPAN = 1e-3
#: a condition in which the zero controller's mean Wk [m/s²] is below this is not scored: there is no comfort to
#: gain (a tenth of ISO 2631-1's 0.01 m/s² perception threshold), e.g. the flat track, where passive moves by
#: ~1e-16 m/s² and any active controller only adds what it makes of sensor noise (report that Wk as it is)
MIN_ZERO_WK_M_S2 = 1e-3
#: the aggregate metrics reported, in order
AGGREGATES = ("iqm", "mean", "median", "optimality_gap")
#: thresholds of the performance profiles
PROFILE_TAUS = np.linspace(-1.0, 1.5, 101)


def _failed(m) -> bool:
    """Ended early (or gave no finite comfort figure): a failure."""
    return m.termination not in (None, "time_limit") or not math.isfinite(m.wk_rms_m_s2)


def score_table(metrics, conditions, zero: str, references, key: str = "wk_rms_m_s2") -> dict:
    """Normalised scores per controller and condition.

    ``metrics``: :class:`~hyperloop_env.metrics.evaluation.EpisodeMetrics` whose ``scenario`` is the
    condition's name. Returns ``{"conditions": {name: {"zero": P, "best_reference": name,
    "best": B, "scored": bool, "why_not": str}}, "scores": {controller: {condition: [scores in
    seed order]}}, "failures": {controller: {condition: n}}}``.
    """
    groups: dict[tuple[str, str], list] = {}
    for m in metrics:
        groups.setdefault((m.controller, m.scenario), []).append(m)
    controllers = list(dict.fromkeys(m.controller for m in metrics))
    info, scores, failures = {}, {c: {} for c in controllers}, {c: {} for c in controllers}
    for cond in conditions:
        zs = groups.get((zero, cond))
        if not zs:
            raise ValueError(f"condition {cond!r}: the zero controller {zero!r} was not evaluated")
        # the anchors come from whole episodes only: a truncated one's Wk covers less track
        whole = [getattr(m, key) for m in zs if not _failed(m)]
        P = float(np.mean(whole)) if whole else math.nan
        cands = []
        for r in references:
            rs = groups.get((r, cond))
            if not rs:
                raise ValueError(f"condition {cond!r}: the reference {r!r} was not evaluated")
            if not any(_failed(m) for m in rs):
                cands.append((float(np.mean([getattr(m, key) for m in rs])), r))
        B, best = min(cands) if cands else (math.nan, None)
        span = P - B
        scored = (math.isfinite(span) and span > MIN_SPAN * abs(P) and span > 0 and P >= MIN_ZERO_WK_M_S2)
        if not whole:
            why = f"every episode of {zero} ended early: no zero point"
        elif best is None:
            why = "every reference ended an episode early: no whole-episode best"
        elif P < MIN_ZERO_WK_M_S2:
            why = (f"{zero} moves by {P:.2g} m/s² (below {MIN_ZERO_WK_M_S2:g}): nothing to gain, only noise to add; "
                   "compare the absolute Wk")
        else:
            why = "" if scored else (f"the best reference ({best}, {B:.4g}) is not better than {zero} ({P:.4g}): "
                                     "a score would divide by ~0")
        info[cond] = {"zero": P, "best_reference": best, "best": B, "scored": scored, "why_not": why}
        for ctrl in controllers:
            ms = sorted(groups.get((ctrl, cond), []), key=lambda m: m.seed)
            if not ms:
                continue
            failures[ctrl][cond] = int(sum(_failed(m) for m in ms))
            if not scored:
                continue
            s = []
            for m in ms:
                v = getattr(m, key)
                if _failed(m) or not math.isfinite(v):
                    s.append(FAILURE_SCORE)
                else:
                    s.append(max((P - v) / span, FAILURE_SCORE))
            scores[ctrl][cond] = s
    return {"conditions": info, "scores": scores, "failures": failures, "key": key, "zero": zero,
            "references": list(references), "failure_score": FAILURE_SCORE}


def score_matrices(table: dict) -> tuple[dict[str, np.ndarray], list[str]]:
    """``{controller: (n_seeds, n_conditions)}`` over the scored conditions every controller has, and those names.

    rliable's layout (runs x tasks); the conditions must have the same number of seeds.
    """
    scored = [c for c, i in table["conditions"].items() if i["scored"]]
    mats = {}
    if not scored:
        return mats, scored
    for ctrl, per in table["scores"].items():
        have = [c for c in scored if c in per]
        if len(have) != len(scored):
            continue
        lens = {len(per[c]) for c in scored}
        if len(lens) != 1:
            raise ValueError(f"{ctrl}: the conditions have different seed counts {sorted(lens)}; the stratified "
                             "bootstrap needs the same number of seeds in each")
        mats[ctrl] = np.array([per[c] for c in scored], dtype=float).T
    return mats, scored


def _aggregate_fn():
    from rliable import metrics

    def fn(x):
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x), metrics.aggregate_median(x),
                         metrics.aggregate_optimality_gap(x, 1.0)])

    return fn


class _seeded:
    """numpy's global generator seeded for a block, and restored after it (rliable draws from it)."""

    def __init__(self, seed: int):
        self.seed = seed

    def __enter__(self):
        self.state = np.random.get_state()
        np.random.seed(self.seed)

    def __exit__(self, *exc):
        np.random.set_state(self.state)
        return False


def aggregate(table: dict, reps: int = 2000, seed: int = 0, confidence: float = 0.95) -> dict:
    """Point estimates and stratified-bootstrap CIs of :data:`AGGREGATES` per controller (rliable).

    Returns ``{controller: {metric: {"value", "low", "high"}}}``. ``seed`` fixes the bootstrap;
    each controller's resamples are drawn from that seed on their own, so a row's interval does not
    depend on which other rows are in the table.
    """
    from rliable import library as rly

    mats, scored = score_matrices(table)
    if not mats or not scored:
        return {}
    out = {}
    for ctrl, mat in mats.items():
        with _seeded(seed):
            points, cis = rly.get_interval_estimates({ctrl: mat}, _aggregate_fn(), reps=reps,
                                                     confidence_interval_size=confidence)
        out[ctrl] = {name: {"value": float(points[ctrl][i]), "low": float(cis[ctrl][0, i]),
                            "high": float(cis[ctrl][1, i])} for i, name in enumerate(AGGREGATES)}
    return out


def performance_profiles(table: dict, taus=PROFILE_TAUS, reps: int = 1000, seed: int = 0) -> dict:
    """Score distributions: per controller, the fraction of episodes scoring above each τ, with CIs (rliable)."""
    from rliable import library as rly

    mats, _ = score_matrices(table)
    if not mats:
        return {}
    profiles = {}
    for c, mat in mats.items():
        with _seeded(seed):
            dist, dist_ci = rly.create_performance_profile({c: mat}, np.asarray(taus), reps=reps)
        profiles[c] = {"fraction": [float(v) for v in dist[c]], "low": [float(v) for v in dist_ci[c][0]],
                       "high": [float(v) for v in dist_ci[c][1]]}
    return {"taus": [float(t) for t in taus], "profiles": profiles}


def condition_means(table: dict) -> dict:
    """Mean score per controller and condition (``None`` where unscored)."""
    return {ctrl: {c: (float(np.mean(v)) if v else None) for c, v in per.items()}
            for ctrl, per in table["scores"].items()}


# --------------------------------------------------------------------------- training runs


def run_matrices(table: dict, runs: dict) -> tuple[dict[str, np.ndarray], list[str], int]:
    """``{method: (n_runs, n_conditions x n_seeds)}``, the scored conditions and the seeds per condition.

    ``runs``: ``{method: [the table's controller label of each run]}`` (a classical controller:
    ``{name: [name]}``). Row ``k`` of a method's matrix is its run ``k``; the columns are the
    tasks, the (condition, seed) pairs, condition by condition and the seeds in order within
    each (rliable's runs x tasks layout, one task per evaluation episode). A method some run of
    which lacks a scored condition is left out, as :func:`score_matrices` leaves out a controller.
    """
    per_label, scored = score_matrices(table)
    if not scored:
        return {}, scored, 0
    mats, n_seeds = {}, 0
    for method, labels in runs.items():
        if not labels:
            raise ValueError(f"{method}: no runs")
        if not all(label in per_label for label in labels):
            continue
        # (seeds, conditions) of each run -> its scores condition by condition, seeds in order within each
        rows = [per_label[label].T.reshape(-1) for label in labels]
        n_seeds = per_label[labels[0]].shape[0]
        if {len(r) for r in rows} != {len(rows[0])}:
            raise ValueError(f"{method}: its runs have different numbers of scored episodes")
        mats[method] = np.array(rows, dtype=float)
    return mats, scored, n_seeds


def _aggregate_runs_fn(n_conditions: int, n_seeds: int):
    """:data:`AGGREGATES` of a runs x (condition, seed) matrix, defined as for one run (rliable's metrics).

    IQM, mean and optimality gap are over every score whatever the layout; the median is hand-written
    because rliable's ``aggregate_median`` takes the median over the matrix's tasks, which here are
    episodes: the median of the per-condition means (over runs and seeds) keeps one run's definition.
    """
    from rliable import metrics

    def fn(x):
        per_condition = x.reshape(x.shape[0], n_conditions, n_seeds).mean(axis=(0, 2))
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x), float(np.median(per_condition)),
                         metrics.aggregate_optimality_gap(x, 1.0)])

    return fn


def aggregate_runs(table: dict, runs: dict, reps: int = 2000, seed: int = 0, confidence: float = 0.95) -> dict:
    """:data:`AGGREGATES` of each method over its runs, with stratified-bootstrap CIs over runs (rliable).

    The bootstrap resamples the runs within each (condition, seed) task (rliable's
    ``StratifiedBootstrap`` on the :func:`run_matrices` layout); ``seed`` as in :func:`aggregate`
    (each method from that seed on its own). Returns ``{method: {metric: {"value", "low", "high"}}}``;
    with one run the interval is the point (nothing to resample: use :func:`aggregate` for a CI
    over episodes).
    """
    from rliable import library as rly

    mats, scored, n_seeds = run_matrices(table, runs)
    out = {}
    for method, mat in mats.items():
        with _seeded(seed):
            points, cis = rly.get_interval_estimates({method: mat}, _aggregate_runs_fn(len(scored), n_seeds),
                                                     reps=reps, confidence_interval_size=confidence)
        out[method] = {name: {"value": float(points[method][i]), "low": float(cis[method][0, i]),
                              "high": float(cis[method][1, i])} for i, name in enumerate(AGGREGATES)}
    return out


def per_run_aggregates(table: dict, runs: dict) -> dict:
    """``{method: [{metric: value} of each run]}``: each run's own point estimates (as :func:`aggregate`'s values)."""
    mats, _ = score_matrices(table)
    fn = _aggregate_fn()
    out = {}
    for method, labels in runs.items():
        if all(label in mats for label in labels):
            out[method] = [dict(zip(AGGREGATES, (float(v) for v in fn(mats[label])))) for label in labels]
    return out


def spread(values) -> dict:
    """``{"min", "q25", "median", "q75", "max"}`` of ``values`` (the spread of a per-run figure over the runs)."""
    v = np.asarray(list(values), dtype=float)
    q = np.percentile(v, [0, 25, 50, 75, 100])
    return dict(zip(("min", "q25", "median", "q75", "max"), (float(x) for x in q)))


def run_profiles(table: dict, runs: dict, taus=PROFILE_TAUS, reps: int = 1000, seed: int = 0) -> dict:
    """Performance profiles over runs: the fraction of all runs' episodes scoring above each τ, with
    CIs from the stratified bootstrap over runs (rliable), and each run's own profile (``"runs"``)."""
    from rliable import library as rly

    mats, _, _ = run_matrices(table, runs)
    taus = np.asarray(taus, dtype=float)
    profiles = {}
    for m, mat in mats.items():
        with _seeded(seed):
            dist, dist_ci = rly.create_performance_profile({m: mat}, taus, reps=reps)
        profiles[m] = {"fraction": [float(v) for v in dist[m]], "low": [float(v) for v in dist_ci[m][0]],
                       "high": [float(v) for v in dist_ci[m][1]],
                       "runs": [[float(np.mean(r > t)) for t in taus] for r in mat]}
    return {"taus": [float(t) for t in taus], "profiles": profiles}


def probability_of_improvement(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """rliable's ``metrics.probability_of_improvement``: P(X > Y) per task (ties count a half), averaged over tasks.

    ``scores_x`` (runs of X x tasks) and ``scores_y`` (runs of Y x the same tasks). The same number as
    rliable's (tests/benchmark/test_runs.py compares them), computed on all run pairs at once: rliable calls
    ``scipy.stats.mannwhitneyu`` once per task, ~0.1 ms each, which over 95 tasks x 2,000 bootstrap
    resamples x a dozen rows is minutes; here it is a broadcast comparison.
    """
    x, y = np.asarray(scores_x, dtype=float), np.asarray(scores_y, dtype=float)
    if x.ndim != 2 or y.ndim != 2 or x.shape[1] != y.shape[1]:
        raise ValueError(f"expected (runs x tasks) matrices with the same tasks, got {x.shape} and {y.shape}")
    gt = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    eq = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float(np.mean(gt + 0.5 * eq))


def improvement_probabilities(table: dict, runs: dict, methods, reps: int = 2000, seed: int = 0,
                              confidence: float = 0.95) -> dict:
    """``{x: {y: {"value", "low", "high"}}}``: P(x > y) of each method ``x`` in ``methods`` over every other row ``y``
    of ``runs``, on the (condition, seed) tasks, with the stratified bootstrap CI over both rows' runs (rliable's
    ``get_interval_estimates`` on the pair, :func:`probability_of_improvement`). Each pair from ``seed`` on its own."""
    from rliable import library as rly

    mats, _, _ = run_matrices(table, runs)
    out = {}
    for x in methods:
        if x not in mats:
            continue
        out[x] = {}
        for y, my in mats.items():
            if y == x:
                continue
            with _seeded(seed):
                points, cis = rly.get_interval_estimates({"pair": (mats[x], my)},
                                                         lambda a, b: np.array([probability_of_improvement(a, b)]),
                                                         reps=reps, confidence_interval_size=confidence)
            out[x][y] = {"value": float(points["pair"][0]), "low": float(cis["pair"][0, 0]),
                         "high": float(cis["pair"][1, 0])}
    return out

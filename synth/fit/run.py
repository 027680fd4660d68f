"""``synth fit``: CMA-ES over evaluations on Dask, resumable from its own log.

The optimiser is CMA-ES (Hansen & Ostermeier 2001, "Completely derandomized self-adaptation in
evolution strategies", Evol. Comput. 9:159-195) from ``cma`` (pycma), on the parameters scaled to
[0, 1] by their bounds.  It is seeded, and it draws from its own random state (the global
numpy state is put back around each of its calls), so the same FIT.toml and target give the same
sequence of candidates.  Each generation's candidates are evaluated on Dask (the sweep's client:
a local cluster, or ``--scheduler``), and every evaluation is appended to
``OUT.partial/evaluations.csv`` as it comes back.  A fit started again on the same OUT replays the
optimiser from its seed and takes each candidate's objective from that log where the candidate
is there (compared exactly), evaluating only the rest: a resumed fit reaches the same result as
an uninterrupted one.  At the end OUT.partial becomes OUT (complete, or not there at all).
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import itertools
import math
import os
import shutil
import time
from pathlib import Path

import numpy as np

from ..exceptions import InputError, SynthError
from ..sweep.experiments import _client, check_dask_options, csv_field, experiment_digest
from . import config as fitcfg
from . import objective as obj

ANALYSIS_SIGNALS = ("t_s", "p_out_Pa")


# --- evaluations (on the workers) -------------------------------------------------------------------
def simulate(problem: dict, values: dict, signals=ANALYSIS_SIGNALS):
    """The SynthesisResult of the parameter ``values`` (physical units): with EMG through the
    sweep's own synth.sweep.experiments.build_run, without through the parametric score (synth.fit.score)."""
    from ..engine import pipeline

    if problem["kind"] == "emg":
        from ..sweep.experiments import build_run

        cfg, act, _ = build_run(problem["exp"], values, origin="fit")
        return pipeline.synthesize(cfg, activation=act, signals=signals)
    from . import score

    return score.scenario(problem, values).synthesize(signals=signals)


def evaluate(problem: dict, target, values: dict) -> dict:
    """One evaluation: the objective and its terms (never raises; a failure has status error)."""
    from ..measures import compare

    try:
        res = simulate(problem, values)
        sim = compare.analyse(res["p_out_Pa"], res.sr_Hz, "simulated", **obj.pitch_kwargs(problem))
        t = obj.terms(obj.measures(sim, target), sim, target, absolute=problem["absolute"])
        return {**t, "objective": obj.total(t, problem["weights"]), "status": "ok"}
    except SynthError as exc:
        status = f"error: {exc}"
    except Exception as exc:  # noqa: BLE001 -- a bug must not take the fit down; it is recorded with its type
        status = f"error: {type(exc).__name__}: {exc}"
    return {"objective": obj.failed(problem["weights"]), "status": status}


# --- the optimiser's own random state ---------------------------------------------------------------
class _OwnRandomState:
    """pycma draws from numpy's global random state: keep its draws apart from everything else."""

    state = None  # numpy's random state as the optimiser left it (None: not yet used)

    @contextlib.contextmanager
    def use(self):
        outer = np.random.get_state()
        if self.state is not None:
            np.random.set_state(self.state)
        try:
            yield
        finally:
            self.state = np.random.get_state()
            np.random.set_state(outer)


def columns(params: list) -> list:
    return (["eval", "generation", "member"] + [p["name"] for p in params] + [f"u:{p['name']}" for p in params]
            + ["objective"] + list(obj.TERMS) + [f"raw_{k}" for k in obj.TERMS] + ["missed_intervals", "status"])


def _read_log(path: Path, cols: list) -> dict:
    """The complete rows of an earlier attempt's evaluations.csv, by eval number."""
    rows = {}
    if not path.exists():
        return rows
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames != cols:
            return rows
        for r in reader:
            if None in r or not r.get("status") or not r["eval"].isdigit():
                continue  # half a line from a killed fit
            try:
                float(r["objective"])
            except ValueError:
                continue
            rows[int(r["eval"])] = r
    return rows


# --- the problem --------------------------------------------------------------------------------
def _emg_problem(fit: dict, emg: str, rec, absolute: bool):
    """(problem, params, base Scenario) of a fit with EMG."""
    import corpora

    from ..scenario.core import Scenario
    from ..sweep.experiments import build_run

    bundled_emg = emg == "bundled" or (Path(emg).exists() and Path(emg).resolve() == Path(corpora.HIHIHI_EMG).resolve())
    if not bundled_emg and not Path(emg).exists():
        raise InputError(f"--emg {emg}: no such file")
    cfg_path = fit["config"]
    if cfg_path == "bundled" or (cfg_path is None and bundled_emg):
        cfg_path = str(corpora.HIHIHI_CONFIG)
    base = {"emg": "bundled" if bundled_emg else str(Path(emg).resolve())}
    if cfg_path is not None and not (bundled_emg and Path(cfg_path) == Path(corpora.HIHIHI_CONFIG)):
        base["config"] = cfg_path
    if fit["channels"]:
        base["channels"] = fit["channels"]
    exp = {"base": base, "design": {"type": "grid", "seed": fit["seed"]}, "factors": {},
           "measures": {"max_syllables": 8}}  # fmt: skip
    if bundled_emg:
        sc = Scenario.bundled(config=cfg_path if "config" in base else None, channels=fit["channels"])
    else:
        sc = Scenario.from_files(emg=base["emg"], config=cfg_path, channels=fit["channels"])
    recorded = [m for m in ("PCA", "CT", "TA", "LCA", "IA") if m in sc.emg_activation.envelope]
    names = fit["parameters"] if fit["parameters"] is not None else fitcfg.default_parameters(recorded)
    params = fitcfg.resolve_parameters(fit, names, sc.config, emg=True)
    for side in ("low", "high"):  # the corners of the box must make valid runs
        build_run(exp, {p["name"]: p[side] for p in params}, validate_only=True, origin=fit["origin"])
    problem = {"kind": "emg", "exp": exp, "weights": fit["weights"], "absolute": absolute}
    return problem, params, sc


# --- the fit -------------------------------------------------------------------------------------
def run_fit(target, out, *, emg=None, config=None, workers=None, scheduler=None, force=False, progress=None,
            echo=print) -> dict:
    """``synth fit``: see the module docstring and docs/fitting.md.  Returns fit.json's content."""
    from ..measures import compare
    from ..results.io import check_output_folder

    t0 = time.perf_counter()
    check_dask_options(workers, scheduler)  # before the target is analysed
    fit = fitcfg.load(config)
    out = Path(out)
    check_output_folder(out, force)  # refused now, before the work, if --force may not replace it
    if emg is not None and fit["span_s"] is not None:
        raise InputError(f"{fit['origin']}: span_s cuts a recording fitted without EMG; with --emg the target and "
                         f"the EMG share one clock, so give the whole target")  # fmt: skip
    x, sr, name, absolute = obj.load_target(target, fit["span_s"])
    pitch_range_Hz = fit["pitch_range_Hz"] or [compare.PITCH_FLOOR_HZ, compare.PITCH_CEILING_HZ]
    rec = compare.analyse(x, sr, name, pitch_floor_Hz=pitch_range_Hz[0], pitch_ceiling_Hz=pitch_range_Hz[1])
    if not rec.voiced_intervals_s:
        raise InputError(f"{target}: no voicing in the target (Praat finds no voiced stretch of at least "
                         f"{compare.MIN_VOICED_S * 1e3:.0f} ms); nothing to fit")  # fmt: skip
    if emg is not None:
        problem, params, base_sc = _emg_problem(fit, emg, rec, absolute)
    else:
        from . import score

        problem, params = score.problem(fit, rec, x.size / sr)
        problem.update(weights=fit["weights"], absolute=absolute)
        base_sc = None
    problem["pitch_range_Hz"] = pitch_range_Hz
    with _client(workers, scheduler, caller="run_fit") as client_box:  # Dask starts while OUT is set up
        return _fit(fit, problem, params, base_sc, rec, target, emg, out, client_box, progress=progress, echo=echo,
                    t0=t0)  # fmt: skip


def _digest(fit, problem, params, target, emg) -> str:
    t = Path(target)
    signal = t / "signals.npz" if (t / "signals.npz").exists() else (t / "audio.wav" if t.is_dir() else t)
    with open(signal, "rb") as f:
        target_sha = hashlib.file_digest(f, "sha256").hexdigest()
    keep = {k: v for k, v in fit.items() if k not in ("origin", "description")}
    return experiment_digest({"fit": keep, "problem": problem, "params": params, "target": target_sha, "emg": str(emg)})


def _fit(fit, problem, params, base_sc, rec, target, emg, out, client_box, *, progress, echo, t0):
    import cma

    from ..engine.progress import Progress
    from ..results.io import PACKAGE, replace_folder, resumable_partial, write_csv_table, write_json

    digest = _digest(fit, problem, params, target, emg)
    partial = resumable_partial(out, "fit_state.json", lambda d: d["digest"] == digest)  # resume only the same fit
    write_json(partial / "fit_state.json",
               {"package": PACKAGE, "digest": digest, "target": str(target), "emg": emg, "config": fit["origin"]})
    cols = columns(params)
    log_path = partial / "evaluations.csv"
    logged = _read_log(log_path, cols)
    write_csv_table(log_path, cols, logged)
    names = [p["name"] for p in params]
    lo = np.array([p["low"] for p in params])
    hi = np.array([p["high"] for p in params])
    u0 = (np.array([p["start"] for p in params]) - lo) / (hi - lo)
    rng = _OwnRandomState()
    opts = {"bounds": [0.0, 1.0], "seed": fit["seed"], "tolx": fit["tolerance"], "maxfevals": fit["max_evaluations"],
            "verbose": -9, "verb_log": 0, "verb_disp": 0, "tolflatfitness": 3}  # fmt: skip
    if fit["population"]:
        opts["popsize"] = fit["population"]
    with rng.use():
        es = cma.CMAEvolutionStrategy(list(u0), fit["sigma0"], opts)
    pop = es.popsize
    echo(f"fitting {len(params)} parameter(s) ({', '.join(names)}) with CMA-ES, population {pop}, at most "
         f"{fit['max_evaluations']} evaluations; {len(logged)} already in {log_path}")  # fmt: skip
    rows = {}
    n_new = 0
    t_evals = None
    n_workers = 0
    with open(log_path, "a", newline="", encoding="utf-8") as f, \
            Progress(fit["max_evaluations"], "fit", enabled=progress, unit="evaluations") as bar:
        w = csv.writer(f)
        client = None
        gen = 0
        best = math.inf
        failed_generation = None
        while not es.stop() and len(rows) + pop <= fit["max_evaluations"]:
            with rng.use():
                X = es.ask()
            U = [np.clip(np.asarray(u, dtype=float), 0.0, 1.0) for u in X]
            fvals = [None] * pop
            todo = []
            for i, u in enumerate(U):
                k = gen * pop + i
                r = logged.get(k)
                if r is not None and all(float(r[f"u:{nm}"]) == float(u[j]) for j, nm in enumerate(names)):
                    rows[k] = r
                    fvals[i] = float(r["objective"])
                else:
                    todo.append(i)
            if todo:
                if client is None:
                    client = client_box.get()
                    n_workers = len(client.scheduler_info().get("workers", {}))
                    target_future = client.scatter(rec, broadcast=True)
                    t_evals = time.perf_counter()
                from distributed import as_completed

                futs = {}
                for i in todo:
                    values = {nm: float(lo[j] + U[i][j] * (hi[j] - lo[j])) for j, nm in enumerate(names)}
                    fut = client.submit(evaluate, problem, target_future, values, pure=False,
                                        key=f"synth-fit-{digest[:12]}-{gen}-{i}")  # fmt: skip
                    futs[fut] = (i, values)
                synced = time.monotonic()
                for fut in as_completed(list(futs)):
                    i, values = futs[fut]
                    res = fut.result()
                    k = gen * pop + i
                    on_unit_scale = {f"u:{nm}": float(U[i][j]) for j, nm in enumerate(names)}
                    row = {"eval": k, "generation": gen, "member": i, **values, **on_unit_scale, **res}
                    row = {c: csv_field(row.get(c, "")) for c in cols}
                    w.writerow([row[c] for c in cols])
                    f.flush()
                    if time.monotonic() - synced > 1.0:
                        os.fsync(f.fileno())
                        synced = time.monotonic()
                    rows[k] = row
                    fvals[i] = float(res["objective"])
                    n_new += 1
                    best = min(best, fvals[i])
                    bar.label = f"fit (best {best:.4g})"
                    bar.update(1)
            else:
                best = min([best] + fvals)
                bar.update(pop)
            gen += 1
            if all(rows[(gen - 1) * pop + i]["status"] != "ok" for i in range(pop)):
                failed_generation = gen - 1  # nothing to rank (pycma fails on a flat generation): stop
                if any(r["status"] == "ok" for r in rows.values()):
                    echo(f"generation {failed_generation}: every one of its {pop} evaluations failed; the fit stops "
                         f"with the best so far")  # fmt: skip
                break
            with rng.use():
                es.tell(X, fvals)
    t_end_evals = time.perf_counter()
    write_csv_table(log_path, cols, rows)  # in evaluation order: the same bytes resumed or not
    if not rows:
        raise InputError(f"{fit['origin']}: max_evaluations = {fit['max_evaluations']} is less than one "
                         f"generation ({pop}); nothing was evaluated")  # fmt: skip
    client_box.stop_in_background()  # the cluster closes while best/ is written (run_fit's stop waits for it)
    result = _finish(fit, problem, params, base_sc, rec, target, emg, partial, rows, es, pop, gen,
                     failed_generation=failed_generation)  # fmt: skip
    client_box.stop()
    wall = time.perf_counter() - t0
    evals_s = (t_end_evals - t_evals) if t_evals is not None else 0.0
    result["timing"] = {"wall_time_s": wall, "evaluations_this_run": n_new, "workers": n_workers,
                        "evaluation_time_s": evals_s,
                        "evaluations_per_s": n_new / evals_s if evals_s > 0 else None}  # fmt: skip
    result["wall_time_s"] = wall
    write_json(partial / "fit.json", result)
    replace_folder(partial, out)  # only over a folder synth wrote (docs/reliability.md, "--force")
    return result


def write_best(problem: dict, base_sc, values: dict, best_dir: Path) -> None:
    """best/: the run folder of the parameter ``values`` (replacing one there).  With EMG its
    figure.png is the EMG run's (the envelopes and the activations above the signals); without,
    the run of the fitted laryngeal score (synth.fit.score), whose figure.png is drawn again
    with the score's activations above the signals (a run of an activation table has no
    activation panel of its own)."""
    from .. import display
    from ..products import png

    if best_dir.exists():
        shutil.rmtree(best_dir)
    if problem["kind"] == "emg":
        base_sc.with_factors(values).write(best_dir, progress=False)
        return
    from . import score

    res = score.scenario(problem, values).write(best_dir, progress=False)
    with np.load(best_dir / "signals.npz") as d:
        tr = display.traces({k: d[k] for k in d.files})
    k = problem.get("n_syllables")
    title = f"the fitted laryngeal score ({k} syllable{'s' * (k != 1)}, synth.fit.score)" if k else "the fitted score"
    png.save(display.plot_run(tr, res["model"], {"title": title}), best_dir / "figure.png")


#: a fitted value within this fraction of its range from a bound is "at its bound" (fit.json's
#: parameters.NAME.at_bound, and the summary line): the optimum may lie beyond it
AT_BOUND_FRACTION = 0.01


def at_bound(value: float, low: float, high: float) -> str | None:
    """"low" or "high" when ``value`` lies within AT_BOUND_FRACTION of [low, high]'s range from that end, else None."""
    u = (value - low) / (high - low)
    return "low" if u <= AT_BOUND_FRACTION else "high" if u >= 1.0 - AT_BOUND_FRACTION else None


def _finish(fit, problem, params, base_sc, rec, target, emg, folder: Path, rows, es, pop, gens, *,
            failed_generation=None) -> dict:
    """best/, fit.png and fit.json's content (wall time added by the caller)."""
    import cma

    from .. import display
    from ..measures import compare
    from ..products import png

    names = [p["name"] for p in params]
    ok = [r for r in rows.values() if r["status"] == "ok"]
    if not ok:
        first = " ".join(rows[min(rows)]["status"].split())
        raise SynthError(f"every one of the {len(rows)} evaluations failed (evaluations.csv in {folder}); the first: "
                         f"{first[:300]}")  # fmt: skip
    best_row = min(ok, key=lambda r: (float(r["objective"]), int(r["eval"])))
    values = {nm: float(best_row[nm]) for nm in names}
    best_dir = folder / "best"
    write_best(problem, base_sc, values, best_dir)
    # the best run as written, measured again: it must give the logged objective
    with np.load(best_dir / "signals.npz") as d:
        x = np.asarray(d["p_out_Pa"], dtype=np.float64)
        sr = float(round(1.0 / (d["t_s"][1] - d["t_s"][0])))
    sim = compare.analyse(x, sr, str(best_dir), **obj.pitch_kwargs(problem))
    m = obj.measures(sim, rec)
    t = obj.terms(m, sim, rec, absolute=problem["absolute"])
    total = obj.total(t, problem["weights"])
    stds_u = np.asarray(es.result.stds, dtype=float)
    corr = np.asarray(es.sm.correlation_matrix, dtype=float) if len(params) > 1 else np.ones((1, 1))
    pairs = sorted(((abs(corr[i, j]), i, j) for i in range(len(params)) for j in range(i + 1, len(params))),
                   reverse=True)[:5]  # fmt: skip
    objectives = [float(rows[k]["objective"]) for k in sorted(rows)]
    history = list(itertools.accumulate(objectives, min, initial=math.inf))[1:]  # the best so far
    result = {
        "target": str(target),
        "emg": None if emg is None else str(emg),
        "kind": problem["kind"],
        "config": fit["origin"],
        "absolute_level": problem["absolute"],
        "pitch_range_Hz": problem["pitch_range_Hz"],
        "parameters": {p["name"]: {"value": values[p["name"]], "start": p["start"], "bounds": [p["low"], p["high"]],
                                   "uncertainty": float(stds_u[i] * (p["high"] - p["low"])),
                                   "at_bound": at_bound(values[p["name"]], p["low"], p["high"])}
                       for i, p in enumerate(params)},
        "at_bounds": [p["name"] for p in params if at_bound(values[p["name"]], p["low"], p["high"])],
        "at_bound_note": f"a value within {AT_BOUND_FRACTION:.0%} of its range from a bound: the best fit may lie "
                         "beyond it; widen FIT.toml's [bounds] if the value is physically possible",
        "uncertainty_note": "the CMA-ES search distribution's standard deviation at the end (sigma times the "
                            "square root of the covariance's diagonal), in the parameter's units: the spread the "
                            "optimiser still explores, not a confidence interval",
        "correlations": [{"parameters": [names[i], names[j]], "r": float(corr[i, j])} for _, i, j in pairs],
        "objective": {"total": total, "logged": float(best_row["objective"]),
                      "terms": {k: {"weight": problem["weights"][k], "term": t[k], "measure": t[f"raw_{k}"],
                                    "scale": obj.SCALES[k], "contribution": problem["weights"][k] * t[k] ** 2}
                                for k in obj.TERMS}},  # fmt: skip
        "measures": {k: m[k] for k in ("onset_differences_s", "offset_differences_s", "f0_rmse_cents",
                                       "f0_frames_compared", "intensity_correlation", "log_spectral_distance_dB",
                                       "voicing_agreement")},  # fmt: skip
        "intensity_correlation_above_floor": obj.intensity_correlation_above_floor(sim, rec),
        "voiced_intervals_s": {"target": [list(v) for v in rec.voiced_intervals_s],
                               "best": [list(v) for v in sim.voiced_intervals_s]},
        "best_evaluation": int(best_row["eval"]),
        "n_evaluations": len(rows),
        "n_failed": len(rows) - len(ok),
        "generations": gens,
        "population": pop,
        "stop": ({"failed_generation": failed_generation} if failed_generation is not None else
                 {k: (v if isinstance(v, (int, float, str)) else str(v)) for k, v in dict(es.stop()).items()}
                 or {"max_evaluations": fit["max_evaluations"]}),  # fmt: skip
        "seed": fit["seed"],
        "optimiser": f"CMA-ES (pycma {cma.__version__})",
    }
    if problem["kind"] == "score":
        result["score"] = problem["score_info"]
    png.save(display.plot_fit(rec, sim, history, objectives, result), folder / "fit.png")
    return result

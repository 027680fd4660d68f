"""The ``synth`` command line.

Exit status: 0 success; 2 bad input, a diverged simulation or an output that could not be written
(a one-line message on stderr, no traceback); 130 interrupted by Ctrl-C, 143 terminated by SIGTERM
(nothing written either way).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys

from .exceptions import InputError, SynthError

EXIT_OK = 0
EXIT_ERROR = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 128 + signal.SIGTERM  # 143


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM: a KeyboardInterrupt, so that everything cleans up
    as for Ctrl-C (a half-written output folder is removed, the output lock let go)."""


def _on_sigterm(signum, frame):
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: a second SIGTERM must not cut the clean-up short
    raise Terminated


def _handling_sigterm():
    """Install :func:`_on_sigterm` (unless SIGTERM is ignored, as for Python's own SIGINT
    handler, or this is not the main thread); returns (installed, the handler to put back)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return False, None
    previous = signal.getsignal(signal.SIGTERM)
    if previous == signal.SIG_IGN:
        return False, None
    signal.signal(signal.SIGTERM, _on_sigterm)
    return True, (signal.SIG_DFL if previous is None else previous)


class _Parser(argparse.ArgumentParser):
    """argparse, but usage errors exit 2 with one line (argparse's own convention)."""

    def error(self, message):
        self.exit(EXIT_ERROR, f"{self.prog}: error: {message}\n")


def _cmd_posture(args) -> int:
    """posture model alone: step responses (Fig. 5) or the Fig. 4 gallery

    Step muscle activations on at t = 0 from the cadaveric position and write OUT/posture.npz and
    OUT/posture.png (as TH2007 Fig. 5), or draw TH2007 Fig. 4."""
    from .products import posturing

    if args.figure4:
        posturing.write_figure4(args.output, param_set=args.parameter_set, force=args.force)
        print(f"wrote {args.output}/figure4.png")
        return EXIT_OK
    levels = posturing.parse_levels(args.activate)
    res = posturing.write_posture(
        args.output, levels, args.duration, param_set=args.parameter_set, dt_s=args.dt, force=args.force
    )
    print(
        f"wrote {args.output}/posture.npz, posture.png, run.json "
        f"(final xi02 {res['xi02_final_m'] * 1e3:.2f} mm, strain {res['strain_final']:+.3f})"
    )
    return EXIT_OK


def _cmd_run(args) -> int:
    """synthesize from EMG (the bundled |hi-hi-hi| case by default) or a configuration

    Synthesize and write OUT/audio.wav, OUT/signals.npz, OUT/figure.png (TH2007 Figs. 6-7) and
    OUT/run.json.  INPUT is an EMG file (.csv .tsv .wav .mat .edf .bdf; then also OUT/emg.npz), a
    CONFIG.toml with [activation] levels, or nothing: the bundled |hi-hi-hi-hi-hi| case
    (reconstructed EMG, see corpora/hihihi/README.md)."""
    from pathlib import Path

    import os

    from .results.io import check_output_folder
    from .scenario import sources
    from .scenario.core import Scenario

    if not args.force and os.path.lexists(args.output):
        check_output_folder(args.output)  # an existing OUT is refused before the inputs are read
    progress = False if args.no_progress else None
    opts = dict(force=args.force, progress=progress, threads=args.threads, figure=not args.no_figure)  # to write
    src = args.input
    if args.replay:
        if src or args.config or args.channels or args.emg_kind or args.emg_rate or args.articulation:
            raise InputError("--replay takes the whole run from run.json: give no other input")
        Scenario.replay(args.replay).write(args.output, **opts)
        print(f"replayed {args.replay} into {args.output}")
        return EXIT_OK
    emg_opts = {"channels": args.channels, "emg_kind": args.emg_kind, "emg_rate": args.emg_rate}
    if src is not None and Path(src).suffix.lower() == ".toml":
        if args.config:
            raise InputError("give either CONFIG.toml or --config, not both")
        if args.channels or args.emg_kind or args.emg_rate:
            raise InputError("--channels, --emg-kind and --emg-rate need an EMG file")
        opened = sources.open_run(config=src)
    else:  # the inputs are opened first, then the scenario is made of them (docs/architecture.md)
        opened = sources.open_run(src, args.config, bundled=src is None, **emg_opts)
    sc = Scenario.of(*opened)
    if args.articulation:
        sc = sc.with_articulation(args.articulation, tier=args.tier, table=args.phone_table)
    elif args.tier or args.phone_table:
        raise InputError("--tier and --phone-table go with --articulation phones.TextGrid")
    for line in sc.emg_activation.log if sc.emg_activation is not None else ():
        print(line, file=sys.stderr)
    res = sc.write(args.output, **opts)
    m = res["model"]
    first = ("audio.wav", "signals.npz", "figure.png", "run.json")  # then the rest, by name
    names = sorted((p.name for p in Path(args.output).iterdir() if not p.name.startswith(".")),
                   key=lambda n: (first.index(n) if n in first else len(first), n))  # fmt: skip
    print(f"wrote {args.output}/{', '.join(names)} ({m.duration_s:g} s at {m.sr_Hz} Hz; audio full scale "
          f"{res['full_scale_Pa']:.3g} Pa)")  # fmt: skip
    return EXIT_OK


def _cmd_figure(args) -> int:
    """draw a run folder's figure.png again

    Draw OUT/figure.png again from OUT/signals.npz, OUT/run.json (and OUT/emg.npz), without
    synthesizing."""
    from pathlib import Path

    from .products.figure import redraw
    from .scenario.core import Scenario

    sc = Scenario.replay(args.folder)  # the Model only: nothing is synthesized
    config = json.loads((Path(args.folder) / "run.json").read_text(encoding="utf-8"))["config"]
    print(f"wrote {redraw(args.folder, sc.model, config)}")
    return EXIT_OK


def _cmd_compare(args) -> int:
    """compare a simulated and a recorded microphone signal (voicing, F0, intensity, spectra)

    Align SIMULATED (a WAV, or a synth run output folder) with RECORDED (a WAV, any rate, mono or
    stereo) and measure voice onsets and offsets, F0, intensity and spectra with Praat
    (parselmouth).  Writes OUT/compare.json, OUT/compare.png and a Praat TextGrid per side.  Each
    side is at most 120 s and 3 000 000 samples, at 1200-384000 Hz (synth.measures.compare: the
    analyses are held in memory); a longer recording is compared a --span at a time.  With
    --batch, folders of each (docs/guide.md, step 2)."""
    from .measures import compare

    if args.batch:
        if args.span or args.recorded_labels:
            raise InputError("--batch compares whole recordings, each with its own STEM.TextGrid or STEM.lab beside "
                             "it: give no --span or --recorded-labels")  # fmt: skip
        res = compare.write_batch(args.output, args.simulated, args.recorded, warp=args.warp, force=args.force,
                                  labels_tier=args.recorded_tier)  # fmt: skip
        print(f"{res['compared']} pairs compared, {res['failed']} failed, {res['unpaired']} unpaired; wrote "
              f"{res['csv']} and {args.output}/pairs/")  # fmt: skip
        if not res["compared"]:
            print(f"synth: error: no pair of {args.simulated} and {args.recorded} was compared (pairs by file stem; "
                  f"see the status column of {res['csv']})", file=sys.stderr)  # fmt: skip
            return EXIT_ERROR
        return EXIT_OK
    if args.recorded_tier and not args.recorded_labels:
        raise InputError("--recorded-tier names a tier of --recorded-labels FILE.TextGrid")
    from .products.compare import write_compare

    res = write_compare(
        args.output,
        args.simulated,
        args.recorded,
        warp=args.warp,
        force=args.force,
        span_s=args.span,
        labels=args.recorded_labels,
        labels_tier=args.recorded_tier,
    )
    for w in res["warnings"]:
        print(f"synth compare: warning: {_one_line(w)}", file=sys.stderr)
    print(compare_summary(res))
    print(f"wrote {args.output}/compare.json, compare.png, simulated.TextGrid, recorded.TextGrid")
    return EXIT_OK


def compare_summary(res: dict) -> str:
    """synth compare's summary line (compare.json's measures; the labelled stops where given, each
    one without a burst or a voicing named by its interval; the durations under --warp)."""
    on = ", ".join(f"{d * 1e3:+.0f}" for d in res["onset_differences_s"])
    off = ", ".join(f"{d * 1e3:+.0f}" for d in res["offset_differences_s"])
    rmse = res["f0_rmse_cents"]
    line = (f"lag {res['lag_s'] * 1e3:.1f} ms; voiced intervals: {len(res['simulated']['voiced_intervals_s'])} "
            f"simulated, {len(res['recorded']['voiced_intervals_s'])} recorded"
            f"{' (from its labels)' if 'labels' in res['recorded'] else ''}; onset differences (ms) [{on}]; "
            f"offset differences (ms) [{off}]; F0 RMSE {'n/a' if rmse is None else f'{rmse:.0f} cents'}; "
            f"intensity r {res['intensity_correlation']:.2f}; LSD {res['log_spectral_distance_dB']:.1f} dB; "
            f"voicing agreement {res['voicing_agreement']:.2f}")  # fmt: skip
    if res["alignment"] == "dtw":
        d = res["durations_s"]
        ratio = "n/a" if d["ratio"] is None else f"{d['ratio']:.2f}"
        line += f"; speech {d['simulated']:.2f} s simulated, {d['recorded']:.2f} s recorded (ratio {ratio})"
    st = res.get("labelled_stops")
    if st is not None:
        line += f"; labelled stops: {st['found']} of {st['total']} found"
        for key, what in (("no_burst_found", "no burst found"), ("no_voicing_found", "no voicing found")):
            if st[key]:
                line += f", {what} in {len(st[key])}: " + ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in st[key][:8])
                line += " ..." if len(st[key]) > 8 else ""
    return line


def _cmd_sweep(args) -> int:
    """run an experiment (factors varied over a base run) on Dask, locally or on a cluster

    Run every run of EXPERIMENT.toml (see synth.sweep.experiments) on Dask and write
    OUT/results.csv (one row per run, written as runs finish; a sweep started again runs only what
    is missing), OUT/measures_vs_factors.png and OUT/timing.json (start-up, runs, the rest).  Says
    how many runs failed; exits 2 (one line quoting the first failure) when every run failed."""
    from .sweep import experiments

    res = experiments.run_sweep(args.experiment, args.output, workers=args.workers, scheduler=args.scheduler,
                                force=args.force, progress=False if args.no_progress else None,
                                echo=lambda line: print(line, file=sys.stderr))  # fmt: skip
    if res["runs"] and res["failed"] == res["runs"]:  # nothing to read in the table: a script must be able to tell
        print(f"synth: error: every one of the {res['runs']} runs failed (their status in {res['table']}); the first: "
              f"{_one_line(res['first_error'])}", file=sys.stderr)  # fmt: skip
        return EXIT_ERROR
    print(
        f"{res['runs']} runs ({res['failed']} failed) in {res['table']}; plots in {args.output}/measures_vs_factors.png"
    )
    return EXIT_OK


def _cmd_fit(args) -> int:
    """fit the larynx to a recording (CMA-ES over synth runs, on Dask): EMG gains and delays, lung pressure

    Fit the run's parameters so that it matches TARGET (a recorded WAV, or a synth run output
    folder, whose absolute level is then fitted too) by compare's measures: with --emg, the EMG's
    gains, delays, lung pressure and held muscles (factors of the sweep's language, FIT.toml's
    parameters); without, a parametric laryngeal score (docs/fitting.md).  Writes OUT/fit.json,
    OUT/fit.png, OUT/evaluations.csv and OUT/best/ (a synth run folder of the best fit); an
    interrupted fit started again resumes from OUT.partial.  The summary line says how many
    evaluations failed and which parameters ended at a bound; a fit none of whose evaluations
    succeeded exits 2 with one line."""
    from .fit import run as fitrun

    res = fitrun.run_fit(args.target, args.output, emg=args.emg, config=args.config, workers=args.workers,
                         scheduler=args.scheduler, force=args.force, progress=False if args.no_progress else None,
                         echo=lambda line: print(line, file=sys.stderr))  # fmt: skip
    print(fit_summary(res))
    print(f"wrote {args.output}/fit.json, fit.png, evaluations.csv, best/")
    return EXIT_OK


def fit_summary(res: dict) -> str:
    """synth fit's summary line: the evaluations (how many failed), the best objective, each
    parameter's value and spread, and every parameter at a bound (fit.json's at_bounds)."""
    ps = res["parameters"]
    fitted = ", ".join(f"{k} = {v['value']:.4g} +- {v['uncertainty']:.2g}" for k, v in ps.items())
    bound = "; ".join(f"{k} = {ps[k]['value']:.4g} is at its {ps[k]['at_bound']} bound "
                      f"{ps[k]['bounds'][ps[k]['at_bound'] == 'high']:g}" for k in res["at_bounds"])  # fmt: skip
    bound = f"; AT A BOUND: {bound} (the best fit may lie beyond it: widen [bounds] in FIT.toml)" if bound else ""
    return (
        f"{res['n_evaluations']} evaluations ({res['n_failed']} failed), best objective "
        f"{res['objective']['total']:.4g}: {fitted}{bound}"
    )


def _cmd_map(args) -> int:
    """the voice-control map: F0, SPL and phonation over a CT x TA grid (Titze et al. 1989)

    Run every combination of constant CT and TA activations (the other muscles held: the modal
    posture LCA 0.5, IA 0.5, PCA 0 unless --hold says otherwise) at one lung pressure, on the sweep
    machinery, and write OUT/map.csv (CT, TA, phonated, F0 from p_out, F0 from the contact cycles,
    SPL) and OUT/map.png (see synth.sweep.voicemap and docs/voice_control.md)."""
    from .products import posturing
    from .sweep import voicemap

    hold = posturing.parse_levels(args.hold, option="--hold")
    settings = voicemap.build(args.pressure, _float_list("ct", args.ct), _float_list("ta", args.ta), hold=hold,
                              vowel=args.vowel, duration_s=args.duration)  # fmt: skip
    res = voicemap.run_map(args.output, settings, workers=args.workers, scheduler=args.scheduler, force=args.force,
                           progress=False if args.no_progress else None,
                           echo=lambda line: print(line, file=sys.stderr))  # fmt: skip
    n_phon = sum(c["phonated"] for c in res["cells"])
    print(
        f"{n_phon} of {len(res['cells'])} cells phonated ({res['failed']} runs failed); wrote {res['csv']}, {res['png']}"
    )
    return EXIT_OK


def _float_list(name: str, text: str) -> list:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"--{name} {text!r}: expected comma-separated levels, e.g. 0,0.2,0.4") from None


def _cmd_studio(args) -> int:
    """a live larynx in the browser: sliders for the muscles and the lungs, sound and views (docs/studio.md)

    Start the studio's local server (Starlette on uvicorn) and open its page: sliders for CT, TA,
    LCA, PCA, IA and the lung pressure, a vowel menu, the sound streamed live, the folds from
    above, the last 50 ms of glottal area, flow and contact, the running F0 and SPL; Save and
    Record write run configurations for synth run.  Also POST /api/synthesize (JSON configuration
    -> audio/wav) and GET /api/health."""
    try:
        from .studio import server
    except ImportError as exc:  # pragma: no cover - the libraries are dependencies
        raise InputError(f"synth studio needs starlette, uvicorn and websockets ({exc})") from None

    host = args.host or "127.0.0.1"
    if args.host and args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"synth studio: warning: listening on {args.host}, not only on this machine: anyone who can reach "
              f"it can use the studio (requests must still name an allowed Host)", file=sys.stderr)  # fmt: skip
    server.serve(host, args.port, open_browser=not args.no_browser, allow_hosts=tuple(args.allow_host or ()),
                 idle_timeout_s=args.idle_timeout)  # fmt: skip
    return EXIT_OK


def _cmd_bench(args) -> int:
    """realtime factor, compile time and memory of the whole pipeline on this machine

    Time synth run on the bundled |hi-hi-hi| and on 60 s of speech (outputs written), the numba
    compile time, a cold run with a warm cache, and peak memory (see synth/bench.py)."""
    from . import bench

    if args.only == "60s":
        res = bench.only_60s(repeat=args.repeat, seconds=args.seconds, figure=not args.no_figure)
        print(
            json.dumps(res, indent=2)
            if args.json
            else f"the {res['audio_s_60s']:g}-s run"
            f"{'' if res['figure'] else ' without the figure'}: {res['wall_s_60s']:.2f} s, "
            f"{res['realtime_factor_60s']:.1f}x realtime (load average {res['load_average']['before'][0]:.1f})"
        )
        return EXIT_OK
    if args.no_figure:
        raise InputError("--no-figure goes with --only 60s")
    res = bench.run(repeat=args.repeat, seconds=args.seconds)
    if args.json:
        print(json.dumps(res, indent=2))
        return EXIT_OK
    print(f"realtime factor, bundled |hi-hi-hi| (2.4 s, outputs written): {res['realtime_factor_hihihi']:.1f}x")
    print(f"realtime factor, {res['audio_s_60s']:g} s of speech (outputs written):  {res['realtime_factor_60s']:.1f}x")
    print(
        f"numba compile time (empty cache): {res['compile_s']:.1f} s; cold synth run with warm cache: "
        f"{res['cold_run_hihihi_s']:.2f} s"
    )
    print(f"peak memory, {res['audio_s_60s']:g} s to disk: {res['peak_memory_MB']:.0f} MB")
    print("split of the 60 s run: " + ", ".join(f"{k[:-2]} {v:.2f} s" for k, v in res["split_60s_s"].items()))
    print(
        f"the 60 s run pipelined {res['wall_s_60s']:.2f} s, serial {res['wall_s_60s_serial']:.2f} s, in memory "
        f"{res['in_memory_60s_s']:.2f} s: {res['ratio_60s_to_in_memory']:.2f}x the synthesis in memory "
        f"(load average {res['load_average']['before'][0]:.1f})"
    )
    return EXIT_OK


def _output_arguments(
    p, out_help="output folder (must not exist)", force_help="replace an existing OUT", *, progress=True
) -> None:
    """-o/--output, --force and (for long work) --no-progress, the same for every subcommand."""
    p.add_argument("-o", "--output", required=True, metavar="OUT", help=out_help)
    p.add_argument("--force", action="store_true", help=force_help)
    if progress:
        p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _workers(text: str) -> int:
    """--workers N: a whole number of at least 1."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n}: need at least 1")
    return n


def _dask_arguments(p) -> None:
    """--workers and --scheduler, the same for every command that runs on Dask."""
    p.add_argument(
        "--workers",
        type=_workers,
        metavar="N",
        help="local worker processes (default: one per core; at most 4 per core)",
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786")


def _command(sub, func) -> argparse.ArgumentParser:
    """The subcommand NAME that runs ``func`` (``_cmd_NAME``): the first paragraph of its
    docstring is its line in ``synth --help``, the rest the description of ``synth NAME --help``."""
    help_, *description = [" ".join(part.split()) for part in (func.__doc__ or "").split("\n\n")]
    p = sub.add_parser(func.__name__.removeprefix("_cmd_"), help=help_, description=" ".join(description))
    p.set_defaults(func=func)
    return p


def build_parser() -> argparse.ArgumentParser:
    import posture

    parser = _Parser(
        prog="synth",
        description="EMG-driven articulatory voice synthesis (Titze & Hunter 2007 posture, "
        "body-cover glottis, wave-reflection tract).",
        epilog="Exit status: 0 ok; 2 bad input, a diverged run or an output that could not be written "
        "(one-line message); 130 interrupted (Ctrl-C); 143 terminated (SIGTERM).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = _command(sub, _cmd_posture)
    p.add_argument(
        "--activate",
        action="append",
        metavar="MUSCLE=LEVEL",
        help="activation 0..1 of CT, TA, LCA, PCA or IA stepped on at t = 0 (repeatable)",
    )
    p.add_argument("--duration", type=float, default=0.3, metavar="S", help="seconds to simulate (default 0.3)")
    p.add_argument("--figure4", action="store_true", help="write OUT/figure4.png (TH2007 Fig. 4) instead")
    p.add_argument(
        "--parameter-set",
        default=posture.DEFAULT_SET,
        choices=sorted(posture.PARAMETER_SETS),
        help=f"posture constants (default {posture.DEFAULT_SET})",
    )
    p.add_argument(
        "--dt", type=float, default=posture.DEFAULT_DT_S, metavar="S", help="RK4 step in s (default %(default)g s)"
    )
    _output_arguments(p, progress=False)

    r = _command(sub, _cmd_run)
    r.add_argument("input", nargs="?", metavar="INPUT", help="EMG file or CONFIG.toml (default: bundled hi-hi-hi)")
    r.add_argument("--config", metavar="CONFIG.toml", help="run configuration for an EMG file ([lungs], [emg], ...)")
    r.add_argument(
        "--channels", metavar="MUSCLES", help="muscles in channel order, e.g. PCA,CT,TA,LCA (- skips a channel)"
    )
    r.add_argument("--emg-kind", choices=("auto", "raw", "rectified", "envelope"),
                   help="treat the EMG as raw (band-pass, rectify, smooth), rectified (smooth only) or envelopes "
                   "(default auto: guessed from each channel's sign and spectrum; docs/emg.md)")  # fmt: skip
    r.add_argument("--emg-rate", type=float, metavar="HZ", help="EMG sample rate, for files that do not state it")
    r.add_argument("--replay", metavar="RUN.json", help="repeat the run recorded in an earlier OUT/run.json exactly")
    r.add_argument(
        "--articulation",
        metavar="PHONES.TextGrid",
        help="move the tract with the phones of a Praat "
        "TextGrid (vowels and stops: docs/articulation.md), on the run's clock",
    )
    r.add_argument("--tier", metavar="NAME", help="the TextGrid's phone tier (default: phones, phone, or the only one)")
    r.add_argument("--phone-table", metavar="TABLE.csv", help="your own label table (label,kind,preset_or_place)")
    r.add_argument(
        "--threads",
        type=int,
        choices=(1, 2),
        help="2: write the outputs on a second thread while the "
        "synthesis goes on (the default on two cores or more); 1: one thread (a cluster's one-core "
        "workers). The same files either way",
    )
    r.add_argument("--no-figure", action="store_true", help="write no figure.png (synth figure OUT draws it later)")
    _output_arguments(r)

    f = _command(sub, _cmd_figure)
    f.add_argument("folder", metavar="OUT", help="a folder written by synth run")

    c = _command(sub, _cmd_compare)
    c.add_argument(
        "simulated", metavar="SIMULATED", help="WAV file or synth run output folder (with --batch: a folder of them)"
    )
    c.add_argument("recorded", metavar="RECORDED", help="WAV file (with --batch: a folder of them)")
    c.add_argument(
        "--warp",
        action="store_true",
        help="align frame by frame by dynamic time warping (within a "
        "Sakoe-Chiba band: the sides' difference plus 10%% of the longer side, at least 1 s); the path is "
        "drawn and the sides' speech durations compared (a warning beyond a ratio of 1.5)",
    )
    c.add_argument(
        "--span",
        nargs=2,
        type=float,
        metavar=("START", "END"),
        help="compare only this stretch of the recording (s of the recording; its times stay on the recording's axis)",
    )
    c.add_argument(
        "--recorded-labels",
        metavar="FILE",
        help="the recording's labels, a Praat .TextGrid (a tier of "
        "phones or of words) or a .lab file: the recorded voiced intervals come from them, and with phones "
        "the VOT of every labelled stop (each reported: found, no burst found, no voicing found)",
    )
    c.add_argument(
        "--recorded-tier",
        metavar="NAME",
        help="the TextGrid's tier (default: phones/phone, else words/word, else the only interval tier)",
    )
    c.add_argument(
        "--batch",
        action="store_true",
        help="SIMULATED and RECORDED are folders, paired by file stem "
        "(run folders by name); writes OUT/compare.csv, a row per stem, and OUT/pairs/STEM.json; a "
        "recording's STEM.TextGrid or STEM.lab beside it are its labels",
    )
    _output_arguments(c, progress=False)

    w = _command(sub, _cmd_sweep)
    w.add_argument("experiment", metavar="EXPERIMENT.toml")
    _output_arguments(
        w, "output folder (resumed if it holds this experiment)", "replace an OUT that holds another experiment"
    )
    _dask_arguments(w)

    v = _command(sub, _cmd_map)
    _output_arguments(v, "output folder (built in OUT.partial, which a map started again resumes)")
    v.add_argument("--pressure", type=float, default=1000.0, metavar="PA", help="lung pressure (Pa, default 1000)")
    levels = ",".join(f"{x:g}" for x in (0, 0.2, 0.4, 0.6, 0.8, 1))
    v.add_argument("--ct", default=levels, metavar="LEVELS", help=f"CT levels (default {levels})")
    v.add_argument("--ta", default=levels, metavar="LEVELS", help=f"TA levels (default {levels})")
    v.add_argument("--hold", action="append", metavar="MUSCLE=LEVEL", help="hold LCA, IA or PCA (repeatable)")
    v.add_argument("--vowel", default="i", help="area-function preset or CSV path (default i)")
    v.add_argument("--duration", type=float, default=0.6, metavar="S", help="seconds per cell (default 0.6)")
    _dask_arguments(v)

    ft = _command(sub, _cmd_fit)
    ft.add_argument("target", metavar="TARGET", help="recorded WAV, or synth run output folder")
    ft.add_argument("--emg", metavar="EMG_FILE", help='the EMG recorded with TARGET (or "bundled")')
    ft.add_argument("--config", metavar="FIT.toml", help="parameters, bounds, weights (default: synth.fit.config's)")
    _output_arguments(ft, "output folder (built in OUT.partial, which a fit started again resumes)")
    _dask_arguments(ft)

    st = _command(sub, _cmd_studio)
    st.add_argument("--port", type=int, default=8765, help="TCP port (default 8765)")
    st.add_argument("--host", help="address to listen on (default 127.0.0.1, this machine only; warns otherwise)")
    st.add_argument(
        "--allow-host",
        action="append",
        metavar="NAME",
        help="another Host name the page may be reached by (with --host; repeatable)",
    )
    st.add_argument("--no-browser", action="store_true", help="do not open the page in a browser")
    st.add_argument(
        "--idle-timeout",
        type=float,
        default=30.0,
        metavar="SECONDS",
        help="close a live page that reports no playback for this long (default 30 s, at most 60; lower it for tests)",
    )

    b = _command(sub, _cmd_bench)
    b.add_argument("--json", action="store_true", help="print JSON")
    b.add_argument("--repeat", type=int, default=3, help="runs per measurement (median; default 3)")
    b.add_argument("--seconds", type=float, default=60.0, help="length of the long run (default 60 s)")
    b.add_argument("--only", choices=("60s",), help="only the long run (to compare two commits run by run)")
    b.add_argument("--no-figure", action="store_true", help="with --only 60s: write no figure.png")
    return parser


def _left_behind(args) -> str:
    """What an interrupted command leaves: nothing, except where it resumes (a sweep keeps its
    finished runs in OUT; a map and a fit keep theirs in OUT.partial)."""
    out = getattr(args, "output", None)
    func = getattr(args, "func", None)
    if func is _cmd_sweep and out:
        return f"the finished runs are kept in {out}: the same command again runs the rest"
    if func in (_cmd_map, _cmd_fit) and out:
        return f"what is finished is kept in {out}.partial: the same command again resumes"
    return "nothing was written"


def _one_line(message) -> str:
    """``message`` as one printable line: a line break, a control or a bidirectional character
    (in a file or channel name, say) is written as its escape, so no name can forge a second
    line of output or reorder what the terminal shows."""
    text = str(message)
    return "".join(c if c.isprintable() else ascii(c)[1:-1] for c in text)


def _input_paths(args) -> list:
    """The paths a command was given other than its OUT (its inputs): every argument that names
    an existing file or folder."""
    import os

    paths = []
    for key, value in vars(args).items():
        for v in value if isinstance(value, (list, tuple)) else [value]:
            if isinstance(v, str) and "\0" in v:  # only from Python: a shell cannot pass one
                raise InputError(f"--{key.replace('_', '-')} {_one_line(v)!r}: holds a NUL byte; no file name can")
            if key != "output" and isinstance(v, (str, os.PathLike)) and str(v) and os.path.lexists(v):
                paths.append(v)
    return paths


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_ERROR
    installed, previous = _handling_sigterm()
    try:
        from .results.io import reading_inputs

        with reading_inputs(_input_paths(args)):  # no OUT replaced under --force may hold them
            return args.func(args)
    except SynthError as exc:
        print(f"synth: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_ERROR
    except Terminated:
        print(f"synth: terminated; {_left_behind(args)}", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"synth: interrupted; {_left_behind(args)}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:  # e.g. disk full while writing: report the path, not a traceback
        where = exc.filename or ""
        print(f"synth: error: {_one_line(f'{where}: {exc.strerror or exc}')}", file=sys.stderr)
        return EXIT_ERROR
    finally:
        if installed:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

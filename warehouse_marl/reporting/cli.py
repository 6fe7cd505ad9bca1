"""``warehouse-marl-report``: turn run directories into a report.

    warehouse-marl-report outputs/ multirun/ --out report           # every run found under both
    warehouse-marl-report results/mpe --out reports/mpe --reps 5000 --seed 1
    warehouse-marl-report runs/ --out report --force                 # replace an earlier report
    warehouse-marl-report results/mpe --out results/mpe/report --page docs/results.md   # + the results page
    warehouse-marl-report studies/small_4ag_ippo --out reports/tuning               # + its search's tuning section
    warehouse-marl-report results --format marl-eval --out exports                  # exports/marl_eval.json

Writes into OUT (default ``report``): ``report.md``, one ``curves_<env>_<length>steps.png`` per
section, ``aggregate.csv`` (one row per section x variant), ``improvement.csv`` (one row per pair)
and ``aggregate.json`` (all of it, per-seed runs and curves included); for RWARE runs covering two or more
fleet sizes, ``fleet_throughput_<length>steps.png`` (deliveries per robot-step against robots),
``fleet_compute_<length>steps.png`` (ms per step against robots) and ``fleet.csv``
(:mod:`warehouse_marl.reporting.scale`). Run directories are only read.
Searches of ``warehouse-marl-tune`` (``tuning/*.db`` under a DIR, or ``--tuning STORAGE_URL``) add a
tuning section. ``--format marl-eval`` writes ``OUT/marl_eval.json`` instead (InstaDeep marl-eval's
JSON: ``reporting/marl_eval.py``). With ``--page FILE`` (formerly ``--readme``), also rewrites the marked results block of FILE
(``reporting/readme.py``): the documentation's results page is ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path

from warehouse_marl.reporting.runs import ReportError, load_runs


def make_report(dirs: Sequence[str | os.PathLike], out: Path, reps: int = 2000, seed: int = 0,
                force: bool = False, page: Path | None = None, tuning: Sequence[str] = ()) -> Path:
    """Find and load the runs under ``dirs``, aggregate them and write the report files into ``out``;
    with ``page``, also replace that markdown file's results block with the summary table.

    The searches of ``warehouse-marl-tune`` found under ``dirs`` (``tuning/*.db``) and in the Optuna
    storages ``tuning`` (URLs) get a tuning section (:mod:`warehouse_marl.reporting.tuning`).

    Returns the path of ``report.md``. Raises ReportError for a missing DIR, no run directories, no
    usable run, an ``out`` inside a run directory, an existing ``out/report.md`` without ``force``, or
    a ``page`` without its pair of markers (checked before anything is written).
    """
    from warehouse_marl.reporting.aggregate import aggregate, write_tables
    from warehouse_marl.reporting.markdown import render_report
    from warehouse_marl.reporting.plots import plot_fleet_compute, plot_fleet_throughput, plot_section
    from warehouse_marl.reporting.readme import check_markers, regenerate_command, replace_block, results_table
    from warehouse_marl.reporting.scale import fleet_figures, render_fleet, write_fleet_table
    from warehouse_marl.reporting.tuning import find_tuning_storages, render_tuning, tuning_sections

    if reps < 1:
        raise ReportError(f"--reps must be >= 1, got {reps}")
    runs, skipped = load_runs(dirs)
    if not runs:
        reasons = "; ".join(f"{s.path}: {s.reason}" for s in skipped)
        raise ReportError(f"no usable runs: every run directory was skipped ({reasons})")
    out = Path(out)
    resolved = out.resolve()
    for path in [run.path for run in runs] + [s.path for s in skipped]:
        if resolved == path or path in resolved.parents:
            raise ReportError(f"--out {out} is inside the run directory {path}; reports never write into run "
                              "directories: choose another --out")
    report = out / "report.md"
    if out.exists() and not out.is_dir():
        raise ReportError(f"--out {out} exists and is not a directory")
    if report.exists() and not force:
        raise ReportError(f"{report} already exists; pass --force to overwrite it")

    if page is not None:
        check_markers(page)  # refuse a file without the markers before any report file is written
    sections = aggregate(runs, reps=reps, seed=seed)
    settings = {"dirs": [str(d) for d in dirs], "reps": reps, "seed": seed, "confidence": 0.95,
                "rliable": metadata.version("rliable")}
    out.mkdir(parents=True, exist_ok=True)
    images = {}
    for section in sections:
        if any(curve.frames for curve in section.curves):
            images[section.slug] = plot_section(section, out / f"curves_{section.slug}.png").name
    write_tables(sections, skipped, out, settings)
    fleets = fleet_figures(runs, reps=reps, seed=seed)
    fleet_images = {}
    for figure in fleets:
        throughput = plot_fleet_throughput(figure, out / f"fleet_throughput_{figure.slug}.png")
        compute = plot_fleet_compute(figure, out / f"fleet_compute_{figure.slug}.png")
        fleet_images[figure.slug] = (throughput.name, compute.name if compute else None)
    if fleets:
        write_fleet_table(fleets, out / "fleet.csv")
    storages = list(dict.fromkeys([*find_tuning_storages(dirs), *tuning]))
    searches = tuning_sections(storages, out) if storages else []
    text = render_report(sections, skipped, settings, images)
    if fleets:
        text += "\n".join(render_fleet(fleets, fleet_images)) + "\n"
    if searches:
        text += "\n" + "\n".join(render_tuning(searches)) + "\n"
    report.write_text(text)
    if page is not None:
        replace_block(page, results_table(sections, regenerate_command(dirs, out, page)))
    return report


def export_marl_eval(dirs: Sequence[str | os.PathLike], out: Path, force: bool = False) -> Path:
    """Write the runs under ``dirs`` as marl-eval JSON, ``out/marl_eval.json``
    (:mod:`warehouse_marl.reporting.marl_eval`); ReportError as :func:`make_report` for bad input."""
    from warehouse_marl.reporting.marl_eval import write_marl_eval

    runs, skipped = load_runs(dirs)
    if not runs:
        raise ReportError("no usable runs: every run directory was skipped ("
                          + "; ".join(f"{s.path}: {s.reason}" for s in skipped) + ")")
    path = Path(out) / "marl_eval.json"
    if path.exists() and not force:
        raise ReportError(f"{path} already exists; pass --force to overwrite it")
    try:
        return write_marl_eval(runs, path)
    except ValueError as error:
        raise ReportError(str(error)) from None


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` (default: the command line), write the report, print where; exit status 2 and
    ``warehouse-marl-report: error: ...`` on bad input."""
    parser = argparse.ArgumentParser(prog="warehouse-marl-report", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dirs", nargs="+", metavar="DIR", help="folders searched recursively for run directories "
                        "(any folder holding both config.yaml and metrics.csv)")
    parser.add_argument("--out", type=Path, default=Path("report"), help="where the report goes (default: report)")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap replications (default: 2000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the bootstrap's RNG (default: 0)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing OUT/report.md")
    parser.add_argument("--page", "--readme", dest="page", type=Path, default=None, metavar="FILE",
                        help="also rewrite FILE's block between the lines <!-- warehouse-marl-report:results:begin --> "
                             "and <!-- warehouse-marl-report:results:end --> with the results table (the docs' results page: docs/results.md; --readme is the older name)")
    parser.add_argument("--tuning", action="append", default=[], metavar="STORAGE",
                        help="an Optuna storage URL of warehouse-marl-tune (repeatable) whose searches get a tuning "
                             "section; tuning/*.db under the DIRs are found without it")
    parser.add_argument("--format", choices=["report", "marl-eval"], default="report",
                        help="report (default): report.md and its tables; marl-eval: OUT/marl_eval.json, the runs in "
                             "InstaDeep marl-eval's JSON (Mava's and BenchMARL's format)")
    args = parser.parse_args(argv)
    try:
        if args.format == "marl-eval":
            path = export_marl_eval(args.dirs, args.out, force=args.force)
            print(f"warehouse-marl-report: wrote {path} (marl-eval JSON)")
            return 0
        report = make_report(args.dirs, args.out, reps=args.reps, seed=args.seed, force=args.force,
                             page=args.page, tuning=args.tuning)
    except ReportError as error:
        parser.error(str(error))
    print(f"warehouse-marl-report: wrote {report} (and its PNGs, aggregate.csv, improvement.csv, aggregate.json)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

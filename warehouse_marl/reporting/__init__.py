"""Reports over finished training runs: ``warehouse-marl-report DIR... [--out OUT]``.

One module per job:

- :mod:`~warehouse_marl.reporting.runs`: find run directories and load what a report needs from
  their ``config.yaml`` and ``metrics.csv``;
- :mod:`~warehouse_marl.reporting.paper`: the paper's published figures, matched by task, protocol
  and algorithm;
- :mod:`~warehouse_marl.reporting.aggregate`: IQM / mean with stratified-bootstrap confidence
  intervals, probability of improvement and learning-curve bands (all through ``rliable``), and the
  CSV / JSON tables;
- :mod:`~warehouse_marl.reporting.scale`: throughput (deliveries per robot-step) and compute per step
  against the number of robots, with the travel-distance bound (the scale study's figures);
- :mod:`~warehouse_marl.reporting.plots`: one learning-curve PNG per section, and the scale figures;
- :mod:`~warehouse_marl.reporting.markdown`: ``report.md``;
- :mod:`~warehouse_marl.reporting.tuning`: the tuning section (searches of ``warehouse-marl-tune``:
  Optuna's plots, the re-run table with Student-t intervals);
- :mod:`~warehouse_marl.reporting.marl_eval`: the runs as InstaDeep marl-eval's JSON
  (``--format marl-eval``; ``export_marl_eval(dirs, out)``, ``marl_eval_data(runs)``);
- :mod:`~warehouse_marl.reporting.cli`: the command line.

From Python: ``make_report(["results/mpe"], Path("report"))`` writes the same files as the command
line and returns the path of ``report.md``; ``load_runs(dirs) -> (runs, skipped)`` gives the
:class:`Run` records (config, per-frame metrics, final greedy return); :data:`PAPER_FIGURES` are the
paper's numbers.

``rliable`` comes with the ``report`` extra (``pip install 'warehouse-marl[report]'``).
"""

from warehouse_marl.reporting.cli import export_marl_eval, make_report
from warehouse_marl.reporting.marl_eval import marl_eval_data
from warehouse_marl.reporting.paper import PAPER_FIGURES, PaperFigure, paper_figure
from warehouse_marl.reporting.runs import ReportError, Run, SkippedRun, find_run_dirs, load_runs

__all__ = ["PAPER_FIGURES", "PaperFigure", "ReportError", "Run", "SkippedRun", "export_marl_eval", "find_run_dirs",
           "load_runs", "make_report", "marl_eval_data", "paper_figure"]

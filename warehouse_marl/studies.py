"""``warehouse-marl-study``: run, list and export the studies of ``conf/study/``.

    warehouse-marl-study paper                                   # the paper's grid, sequentially
    warehouse-marl-study paper study.frames=200000 study.seeds=2 hydra/launcher=joblib
    warehouse-marl-study paper hydra/launcher=slurm hydra.launcher.partition=gpu
    warehouse-marl-study mpe hydra/launcher=ray_local
    warehouse-marl-study paper --cfg job                         # inspect, as for warehouse-marl-train
    warehouse-marl-study export studies/paper/paper_protocol_200000_frames results/paper_quick
    warehouse-marl-study list

``warehouse-marl-study NAME OVERRIDE...`` is ``warehouse-marl-train study=NAME OVERRIDE...``: a study
config sets ``hydra.mode: MULTIRUN``, its grid (``hydra.sweeper.params``), its budget (``study.frames``,
``study.seeds``), its protocol (``study.protocol``: RWARE episode length) and where the runs go:
``studies/<name>/<protocol>_protocol_<frames>/<grid entry>/<env>/seed_<n>``, a path that depends only
on what the run is, so a rerun of the same command finds its runs: a finished run is skipped, an
interrupted one resumes from ``checkpoints/last.pt`` (``resume=auto``:
:mod:`warehouse_marl.training.resume`), and nothing is overwritten. ``export`` copies the small,
machine-independent files of a study's finished runs (``--all``: every run) into ``results/``
(:mod:`warehouse_marl.reporting.export`).

A study whose YAML lists ``study.sections`` (``conf/study/scale.yaml``) is the union of several grids:
each section names its experiments, envs and extra overrides, and this command runs the training app
once per section (one Hydra multirun each, one after another, into the study's one directory), so a
method runs only on the envs its section lists. ``study.sections.NAME.env=[...]`` narrows a section,
``~study.sections.NAME`` leaves it out.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

# Their earlier home was this module; tests and notebooks import them from here.
from warehouse_marl.reporting.export import ABSOLUTE_PATH, export_study  # noqa: F401
from warehouse_marl.training.config import check_renamed
from warehouse_marl.training.resolvers import fraction  # noqa: F401
from warehouse_marl.training.resume import prepare_run_dir  # noqa: F401
from warehouse_marl.training.threads import available_cpus, threads_per_job  # noqa: F401

STUDY_DIR = Path(__file__).resolve().parent.parent / "conf" / "study"
OWN_KEYS = ("study",)  # what a study sets itself; an override of them is refused


def study_folder():
    """``conf/study/`` as installed (``warehouse_marl.conf.study``), else the checkout's folder: a
    ``Traversable`` or ``Path`` (both offer ``/``, ``iterdir`` and ``read_text``)."""
    from importlib import resources

    try:
        folder = resources.files("warehouse_marl.conf") / "study"
        if folder.is_dir():
            return folder
    except ModuleNotFoundError:
        pass
    return STUDY_DIR


def study_names() -> list[str]:
    """The studies shipped in ``conf/study/`` (installed as ``warehouse_marl.conf.study``)."""
    return sorted(entry.name[:-5] for entry in study_folder().iterdir() if entry.name.endswith(".yaml"))


def study_file_text(name: str) -> str:
    """The text of ``conf/study/<name>.yaml`` (installed as ``warehouse_marl.conf.study``)."""
    return (study_folder() / f"{name}.yaml").read_text()


USAGE = ("usage: warehouse-marl-study NAME [OVERRIDE ...] | export SWEEP_DIR OUT [--all] | list\n"
         "  NAME: a study of conf/study/ ({names}); OVERRIDES and Hydra's flags as for warehouse-marl-train,\n"
         "  e.g. study.frames=200000 study.seeds=2 study.protocol=paper|standard hydra/launcher=joblib")


def study_command(name: str, overrides: Sequence[str]) -> list[str]:
    """The training app's command line that runs study ``name`` with ``overrides``.

    Raises SystemExit naming the valid studies for an unknown ``name``, and for an override of what
    the study sets itself (``study=``, ``-m``: the study is a multirun) or that names a renamed group
    (``variant=X``: now ``experiment=X``).
    """
    names = study_names()
    if name not in names:
        raise SystemExit(f"warehouse-marl-study: unknown study {name!r}; valid choices: {names} (or export, list)\n"
                         f"{USAGE.format(names=', '.join(names))}")
    try:
        check_renamed(overrides)
    except ValueError as error:
        raise SystemExit(f"warehouse-marl-study: {error}") from None
    bad = [a for a in overrides if a in ("-m", "--multirun") or a.split("=")[0].lstrip("+~") in OWN_KEYS]
    if bad:
        raise SystemExit(f"warehouse-marl-study: {bad[0]!r} is set by the study itself; pass overrides such as "
                         f"study.frames=... or hydra/launcher=...")
    return [sys.executable, "-m", "warehouse_marl.train", f"study={name}", *overrides]


SECTION_KEYS = ("experiment", "env", "overrides")
GRID_KEYS = ("hydra.sweeper.params.experiment", "hydra.sweeper.params.env")


def study_sections(name: str, overrides: Sequence[str]) -> dict[str, dict[str, list[str]]]:
    """The sections of study ``name`` as composed with ``overrides`` (``study.sections``: section name ->
    ``{"experiment": [...], "env": [...], "overrides": [...]}``), in the YAML's order; empty for a study
    of one grid (``hydra.sweeper.params``).

    A study of sections is the union of their grids (experiment x env x seed each), so that a method
    runs only on the envs its section lists (conf/study/scale.yaml: VDN and QMIX up to 16 robots).
    Raises SystemExit for a section without experiments or envs, an unknown section key, and an override
    of the grid itself (``hydra.sweeper.params.experiment`` / ``env``: set ``study.sections.NAME.env=[...]``).
    """
    from hydra import compose, initialize_config_module
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from warehouse_marl.training.config import register_schemas

    if not OmegaConf.select(OmegaConf.create(study_file_text(name)), "study.sections", default=None):
        return {}  # one grid: the training app composes (and checks) it
    register_schemas()
    try:
        with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
            config = compose(config_name="config", overrides=[f"study={name}", "run_dir=unused", *overrides])
    except (HydraException, OmegaConfBaseException, ValueError) as error:
        raise SystemExit(f"warehouse-marl-study: study {name!r} with {list(overrides)}: {error}") from None
    sections = OmegaConf.to_container(config.study, resolve=False).get("sections") or {}
    grid = [a for a in overrides if a.split("=")[0].lstrip("+~") in GRID_KEYS]
    if grid:
        raise SystemExit(f"warehouse-marl-study: {grid[0]!r}: study {name!r} sweeps its sections "
                         f"({', '.join(sections)}); choose a section's grid with study.sections.NAME.env=[...] or "
                         f"study.sections.NAME.experiment=[...], leave one out with ~study.sections.NAME")
    out = {}
    for section, spec in sections.items():
        spec = dict(spec or {})
        unknown = sorted(set(spec) - set(SECTION_KEYS))
        if unknown:
            raise SystemExit(f"warehouse-marl-study: study.sections.{section}.{unknown[0]} is not a section key; "
                             f"valid keys: {list(SECTION_KEYS)}")
        listed = {key: [str(value) for value in (spec.get(key) or [])] for key in SECTION_KEYS}
        for key in ("experiment", "env"):
            if not listed[key]:
                raise SystemExit(f"warehouse-marl-study: study.sections.{section}.{key} is empty; a section lists "
                                 f"the experiments and the envs it sweeps")
        out[str(section)] = listed
    return out


def section_command(command_line: Sequence[str], name: str, section: dict[str, list[str]]) -> list[str]:
    """The training app's command line for one section of a study: the study's command line with the
    section's grid (quoted: a comma-separated list is one value of the sweeper's key), its overrides and
    ``study.section=NAME`` (recorded in each run's config.yaml) before the user's overrides."""
    head, user = list(command_line[:4]), list(command_line[4:])
    grid = [f"hydra.sweeper.params.experiment='{','.join(section['experiment'])}'",
            f"hydra.sweeper.params.env='{','.join(section['env'])}'"]
    return [*head, *grid, *section["overrides"], f"study.section={name}", *user]


def main(arguments: Sequence[str] | None = None) -> None:
    arguments = list(sys.argv[1:] if arguments is None else arguments)
    names = study_names()
    usage = USAGE.format(names=", ".join(names))
    if not arguments or arguments[0] in ("-h", "--help"):
        print(usage)
        raise SystemExit(0 if arguments else 2)
    command, rest = arguments[0], arguments[1:]
    if command == "list":
        print("\n".join(names))
        return
    if command == "export":
        every = "--all" in rest
        rest = [a for a in rest if a != "--all"]
        if len(rest) != 2:
            raise SystemExit(f"warehouse-marl-study: export needs SWEEP_DIR and OUT\n{usage}")
        from warehouse_marl.reporting.runs import ReportError

        try:
            copied = export_study(Path(rest[0]), Path(rest[1]), finished_only=not every)
        except (ValueError, ReportError) as error:
            raise SystemExit(f"warehouse-marl-study: {error}") from None
        print(f"warehouse-marl-study: copied {len(copied)} files into {rest[1]}")
        return
    command_line = study_command(command, rest)
    sections = study_sections(command, rest)
    sys.stdout.flush()
    sys.stderr.flush()
    if not sections:
        # The training app in this process's place (same pid, signals and exit status): the apps are
        # siblings that never import each other, and the study is nothing but the app with study=NAME.
        os.execv(command_line[0], command_line)
    for name, section in sections.items():
        print(f"warehouse-marl-study: section {name!r}: {', '.join(section['experiment'])} x "
              f"{', '.join(section['env'])}", flush=True)
        status = subprocess.call(section_command(command_line, name, section))
        if status != 0:
            raise SystemExit(f"warehouse-marl-study: section {name!r} failed (exit status {status}); the sections "
                             f"before it are done: the same command again skips their finished runs")


if __name__ == "__main__":
    main()

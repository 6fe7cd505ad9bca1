"""``warehouse-marl-train``: the Hydra training app.

    warehouse-marl-train                                   # IPPO on tiny-2ag, the default run
    warehouse-marl-train algo=qmix experiment=paper_default
    warehouse-marl-train -m algo=qmix,ippo seed=0,1,2      # a sweep
    warehouse-marl-train hydra.run.dir=outputs/my_run resume=true   # continue a killed run
"""

from __future__ import annotations

import difflib
import hashlib
import re
import sys

import hydra
from omegaconf import DictConfig, OmegaConf

from warehouse_marl.studies import prepare_run_dir, register_resolvers
from warehouse_marl.training.config import register_schemas, to_settings

CONFIG_MODULE = "warehouse_marl.conf"
MAX_JOB_DIR = 120


def job_dir_name(job_number, overrides) -> str:
    """A sweep job's directory: ``<job number>_<its overrides>``, safe as one path component.

    The job number makes it unique within the sweep; the overrides make it readable. Characters
    other than letters, digits and ``._=,+-`` become ``_``; a long name is cut and ends with a hash
    of the full one, so it stays unique and the same on a rerun.
    """
    text = str(overrides or "")
    safe = re.sub(r"[^A-Za-z0-9._=,+\-]", "_", text)
    if len(safe) > MAX_JOB_DIR:
        safe = safe[:MAX_JOB_DIR - 9] + "-" + hashlib.sha1(text.encode()).hexdigest()[:8]
    return f"{job_number}_{safe}" if safe else str(job_number)


if not OmegaConf.has_resolver("job_dir"):
    OmegaConf.register_new_resolver("job_dir", job_dir_name)
register_resolvers()
register_schemas()


@hydra.main(version_base="1.3", config_path=f"pkg://{CONFIG_MODULE}", config_name="config")
def run(cfg: DictConfig) -> float:
    from pathlib import Path

    from warehouse_marl.training import CheckpointError, Trainer

    try:
        settings = to_settings(cfg)
        if settings.resume == "auto":
            state, final = prepare_run_dir(Path(settings.run_dir), settings.train.total_frames)
            if state == "finished":
                print(f"{settings.run_dir}: finished earlier (greedy team return {final:.2f}); skipped")
                return final
            settings.resume = state == "resume"
        trainer = Trainer(settings)
    except (ValueError, CheckpointError) as error:
        raise SystemExit(f"warehouse-marl-train: {error}") from None
    final = trainer.run()
    stats = "".join(f", {name} {final[f'eval/{name}']:.2f}" for name in trainer.stats[:1])
    if "eval_sampled/team_return" in final:
        stats += f"; with sampled actions {final['eval_sampled/team_return']:.2f}"
    print(f"{settings.algo.name} on {trainer.family.describe()}: greedy team return {final['eval/team_return']:.2f} "
          f"(mean per agent {final['eval/agent_return']:.2f}{stats}) after {trainer.frames:,} frames in "
          f"{trainer.wall_time / 60:.1f} min; run directory {settings.run_dir}")
    return final["eval/team_return"]


def check_overrides(arguments: list[str]) -> None:
    """Compose the config with the command line's overrides and explain a mistyped key.

    Hydra's own message for an unknown key does not list the valid ones; this does, with the
    closest match. Sweeps (``a=1,2``) are checked value by value.
    """
    from hydra import compose, initialize_config_module
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import ConfigCompositionException, HydraException

    overrides = [a for a in arguments if "=" in a and not a.startswith("-") and not a.lstrip("+~").startswith("hydra")]
    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except HydraException as error:
        raise SystemExit(f"warehouse-marl-train: cannot parse the overrides: {error}") from None
    first = [_first_value(o) for o in parsed]
    variants = [first]
    for index, override in enumerate(parsed):
        if override.is_sweep_override():
            for value in list(override.sweep_string_iterator())[1:]:
                variants.append(first[:index] + [f"{override.get_key_element()}={value}"] + first[index + 1:])
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        for variant in variants:
            try:
                compose(config_name="config", overrides=variant)
            except ConfigCompositionException as error:
                raise SystemExit(f"warehouse-marl-train: {_explain(error, variant, compose)}") from None


def _first_value(override) -> str:
    if override.is_sweep_override():
        return f"{override.get_key_element()}={next(iter(override.sweep_string_iterator()))}"
    return override.input_line


def _explain(error: Exception, overrides: list[str], compose) -> str:
    message = str(error)
    cause = str(error.__cause__ or "").strip()
    if not ("not in struct" in message + cause or "Could not override" in message):
        # A type or value problem: Hydra's cause names it (e.g. "could not be converted to Float").
        return f"{message}: {cause.splitlines()[0]}" if cause else message
    key = message.split("'")[1] if "'" in message else ""
    remaining = [o for o in overrides if not o.split("=")[0].lstrip("+~") == key]
    try:
        base = compose(config_name="config", overrides=remaining)
    except Exception:  # the rest of the overrides is broken too: report Hydra's message
        return message
    # The first component of the key that does not exist is the mistyped one.
    parts = key.split(".")
    node, depth = base, 0
    while depth < len(parts) - 1 and isinstance(node, DictConfig) and parts[depth] in node:
        node, depth = node[parts[depth]], depth + 1
    parent, leaf = ".".join(parts[:depth]), parts[depth]
    valid = sorted(node.keys()) if isinstance(node, DictConfig) else []
    close = difflib.get_close_matches(leaf, valid, n=1)
    hint = f" Did you mean '{parent + '.' if parent else ''}{close[0]}'?" if close else ""
    return f"unknown config key '{key}'.{hint} Valid keys of '{parent or '<root>'}': {valid}"


def name_sweep_jobs_by_swept_keys(arguments: list[str]) -> list[str]:
    """Add an override so that a sweep job's directory names only the keys the sweep varies.

    Hydra's ``override_dirname`` lists every command-line override; the fixed ones (budgets,
    paths) are the same for every job and only make the names long. The job number in the
    directory name keeps jobs unique either way.
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    if not any(a in ("-m", "--multirun") for a in arguments) or any("override_dirname" in a for a in arguments):
        return arguments
    overrides = [a for a in arguments if "=" in a and not a.startswith("-") and not a.lstrip("+~").startswith("hydra")]
    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except HydraException:
        return arguments  # check_overrides reports it
    fixed = sorted({o.get_key_element().lstrip("+~") for o in parsed if not o.is_sweep_override()} | {"resume"})
    return [*arguments, f"hydra.job.config.override_dirname.exclude_keys=[{','.join(fixed)}]"]


def main() -> None:
    check_overrides(sys.argv[1:])
    sys.argv = [sys.argv[0], *name_sweep_jobs_by_swept_keys(sys.argv[1:])]
    run()


if __name__ == "__main__":
    main()

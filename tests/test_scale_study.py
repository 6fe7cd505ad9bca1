"""The scale study (conf/study/scale.yaml, issue 29): its grid of sections, the budgets per rung, the
command lines warehouse-marl-study runs, the policy timer of the evaluation, and the report's scale
figures on hand-made run records (deliveries per robot-step computed by hand)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

import warehouse_marl.train  # noqa: F401  (registers the resolvers and schemas)
from warehouse_marl.envs.rware.config import make_config
from warehouse_marl.studies import main, section_command, study_command, study_sections
from warehouse_marl.training import to_settings
from warehouse_marl.training.resolvers import budget_scale_name, study_budget

CONF = Path(__file__).resolve().parent.parent / "conf"
LADDER = ["tiny_2ag", "small_4ag", "medium_6ag", "scale_8ag", "scale_16ag", "scale_32ag", "scale_64ag", "scale_128ag"]


def settings(*overrides: str):
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        return to_settings(compose(config_name="config", overrides=["run_dir=unused", "study=scale", *overrides]))


def grid(sections) -> set[tuple[str, str]]:
    return {(experiment, env) for section in sections.values() for experiment in section["experiment"]
            for env in section["env"]}


def test_the_grid_is_the_ladder_times_the_methods_with_value_decomposition_up_to_16_robots():
    sections = study_sections("scale", [])
    cells = grid(sections)
    for env in LADDER:
        assert {"random", "planner", "ippo", "mappo", "ippo_allocation", "mappo_allocation"} <= {
            e for e, v in cells if v == env}, env
    robots = {env: make_config(OmegaConf.load(CONF / "env" / f"{env}.yaml").task).n_agents for env in LADDER}
    assert [robots[env] for env in LADDER] == [2, 4, 6, 8, 16, 32, 64, 128]
    decomposition = {env for experiment, env in cells if experiment in ("vdn", "qmix")}
    assert decomposition == {env for env in LADDER if robots[env] <= 16}
    assert {(e, v) for e, v in cells if e in ("ippo_tarmac", "ippo_msg_bits")} == {
        (e, v) for e in ("ippo_tarmac", "ippo_msg_bits") for v in ("scale_16ag", "scale_32ag")}
    assert {e for e, v in cells if v == "continuous_large_16"} == {"random", "scripted", "ippo", "qmix_gru"}
    # what the cells are: VDN / QMIX MLP agents on the concatenated observations, message bits, TarMAC, the mask
    section_of = {(e, v): (name, s["overrides"]) for name, s in sections.items() for e in s["experiment"] for v in s["env"]}
    for cell in [("qmix", "scale_16ag"), ("ippo_msg_bits", "scale_32ag"), ("ippo_tarmac", "scale_16ag"),
                 ("qmix_gru", "continuous_large_16"), ("scripted", "continuous_large_16"), ("mappo", "scale_128ag"),
                 ("ippo_allocation", "scale_64ag"), ("mappo_allocation", "tiny_2ag")]:
        config = settings(f"experiment={cell[0]}", f"env={cell[1]}", *section_of[cell][1])
        assert config.env.action_mask and config.resume == "auto" and config.study.seeds >= 3
        assert config.train.eval_interval * 10 == config.train.total_frames or \
            config.algo.name in ("random", "planner", "scripted")
        if config.algo.name in ("qmix", "vdn"):
            assert config.model.name == ("gru" if cell[0] == "qmix_gru" else "mlp")
        if cell[0] in ("qmix", "vdn"):
            assert config.env.state == "concat"
        if config.env.family == "rware":
            assert (config.env.overrides.msg_bits or 0) == (1 if cell[0] == "ippo_msg_bits" else 0)
        assert (config.model.comm == "tarmac") == (cell[0] == "ippo_tarmac")
        assert config.model.agent_id
        assert config.env.family != "rware" or config.env.task_allocation == cell[0].endswith("_allocation")
        if config.algo.name in ("ippo", "mappo") and config.env.family == "rware":  # 64 warehouses from 32 robots
            assert config.algo.num_envs == (64 if robots[cell[1]] >= 32 else 512)


def test_every_learner_of_a_rung_trains_the_rungs_budget_and_the_references_their_own():
    raw = OmegaConf.load(CONF / "study" / "scale.yaml").study
    budgets, fixed = dict(raw.budgets), dict(raw.fixed_budgets)
    assert set(budgets) == {*LADDER, "continuous_large_16"}
    for env, experiments in [("scale_16ag", ["mappo", "qmix"]), ("scale_128ag", ["ippo"])]:
        frames = {settings(f"experiment={e}", f"env={env}").train.total_frames for e in experiments}
        assert frames == {budgets[env]}
    assert settings("experiment=planner", "env=scale_128ag").train.total_frames == fixed["planner"]
    assert settings("experiment=random", "env=small_4ag").train.total_frames == fixed["random"]
    # the straight-line script: one 200-step episode in each of its warehouses, and it drives the env of its cell
    scripted = settings("experiment=scripted", "env=continuous_large_16")
    assert scripted.train.total_frames == fixed["scripted"] == scripted.algo.num_envs * 200
    assert (scripted.algo.env_family, scripted.algo.env_task) == ("continuous", "large-16")
    # a factor on every budget, rounded down to whole batches (IPPO's 25,600 frames), at least one
    assert settings("experiment=ippo", "env=tiny_2ag", "study.budget_scale=0.1").train.total_frames == \
        budgets["tiny_2ag"] // 10 // 25_600 * 25_600
    assert settings("experiment=qmix", "env=tiny_2ag", "study.budget_scale=1e-6").train.total_frames == 640
    with pytest.raises(Exception, match="study.budget_scale must be > 0"):
        settings("experiment=ippo", "env=tiny_2ag", "study.budget_scale=0")


def test_the_budget_resolver_by_hand():
    budgets, fixed = {"tiny_2ag": 1000, "big": 25_600}, {"planner": 400}
    assert study_budget(budgets, fixed, "tiny_2ag", "ippo", 1.0, 300) == 900  # 3 whole batches of 300
    assert study_budget(budgets, fixed, "big", "qmix", 0.5, 640) == 12_800
    assert study_budget(budgets, fixed, "big", "planner", 1.0, 400) == 400  # the algorithm's own, whatever the env
    assert study_budget(budgets, fixed, "tiny_2ag", "ippo", 0.01, 300) == 300  # at least one batch
    with pytest.raises(ValueError, match=r"no budget for env 'small'.*\['big', 'tiny_2ag'\].*study.budgets.small=FRAMES"):
        study_budget(budgets, fixed, "small", "ippo", 1.0, 300)
    assert (budget_scale_name(1), budget_scale_name(0.001)) == ("rung_budgets", "rung_budgets_x0.001")


def test_the_study_runs_one_multirun_per_section_and_refuses_an_override_of_the_grid():
    sections = study_sections("scale", ["study.seeds=1", "study.sections.ppo.env=[tiny_2ag,scale_8ag]",
                                        "~study.sections.continuous"])
    assert list(sections) == ["references", "ppo", "ppo_large", "allocation", "allocation_large",
                              "value_decomposition", "communication", "communication_large"]
    assert sections["ppo"]["env"] == ["tiny_2ag", "scale_8ag"]
    command = section_command(study_command("scale", ["study.seeds=1"]), "value_decomposition",
                              sections["value_decomposition"])
    assert command[1:] == ["-m", "warehouse_marl.train", "study=scale", "hydra.sweeper.params.experiment='vdn,qmix'",
                           "hydra.sweeper.params.env='tiny_2ag,small_4ag,medium_6ag,scale_8ag,scale_16ag'",
                           "env.state=concat", "study.section=value_decomposition", "study.seeds=1"]
    with pytest.raises(SystemExit, match="study.sections.NAME.env"):
        main(["scale", "hydra.sweeper.params.env=scale_64ag"])
    with pytest.raises(SystemExit, match=r"study.sections.ppo.envs is not a section key"):
        study_sections("scale", ["+study.sections.ppo.envs=[tiny_2ag]"])
    with pytest.raises(SystemExit, match="study.sections.ppo.experiment is empty"):
        study_sections("scale", ["study.sections.ppo.experiment=[]"])
    assert study_sections("paper", []) == {}  # a study of one grid is one multirun, as before


def test_the_evaluation_times_the_policy_and_removes_its_hooks():
    from warehouse_marl.algorithms.random import UniformActions  # noqa: F401
    from warehouse_marl.training.episodes import PolicyTimer, run_episodes
    from warehouse_marl.training.trainer import assemble

    config = settings("experiment=random", "env=tiny_2ag", "train.eval_episodes=2")
    assembly = assemble(config, 2, seed=0)
    policy = assembly.parts.greedy_policy
    calls = []
    policy.register_forward_hook(lambda *args: calls.append(1))
    results = run_episodes(policy, assembly.base_env, assembly.env_info, 20, assembly.stats)
    assert len(calls) == 20 and results["eval/ms_per_step"] >= 0.0
    assert len(policy._forward_hooks) == 1 and not policy._forward_pre_hooks  # ours are gone, the caller's stays
    with PolicyTimer(lambda td: td) as timer:  # a plain callable is not timed
        pass
    assert timer.seconds == 0.0


# ---------------------------------------------------------------------------------------- the figures' data
def write_run(root: Path, name: str, *, task: str, algo: str, seed: int, deliveries: float | None,
              team_return: float, reward_type: str | None = None, planner_ms: list[float] = (),
              eval_ms: list[float] = ()) -> Path:
    """A run directory as the trainer writes it: two evaluation rows (the final one carries ``deliveries``)."""
    run = root / name
    run.mkdir(parents=True)
    OmegaConf.save(OmegaConf.create({
        "env": {"name": task.replace("-", "_"), "family": "rware", "task": task, "action_mask": True,
                "overrides": {"max_steps": None, "reward_type": reward_type}},
        "algo": {"name": algo}, "model": {"name": "mlp"}, "seed": seed, "experiment": algo,
        "train": {"total_frames": 2000}}), run / "config.yaml")
    rows = [{"frames": 1000, "train/wall_time": 1.0, **({"planner/ms_per_step": planner_ms[0]} if planner_ms else {})},
            {"frames": 1000, "eval/team_return": 0.0, **({"eval/ms_per_step": eval_ms[0]} if eval_ms else {})},
            {"frames": 2000, "train/wall_time": 2.0, **({"planner/ms_per_step": planner_ms[1]} if planner_ms else {})},
            {"frames": 2000, "eval/team_return": team_return,
             **({"eval/deliveries": deliveries} if deliveries is not None else {}),
             **({"eval/ms_per_step": eval_ms[1]} if eval_ms else {})}]
    columns = list(dict.fromkeys(key for row in rows for key in row))
    with open(run / "metrics.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    return run


def test_deliveries_per_robot_step_and_step_times_by_hand(tmp_path):
    pytest.importorskip("rliable")
    from warehouse_marl.reporting.cli import make_report
    from warehouse_marl.reporting.runs import load_runs
    from warehouse_marl.reporting.scale import fleet_figures

    runs = tmp_path / "runs"
    # tiny-2ag: 2 robots x 500 steps = 1000 robot-steps; small-4ag: 4 x 500 = 2000
    write_run(runs, "planner_tiny", task="tiny-2ag", algo="planner", seed=0, deliveries=31, team_return=31,
              planner_ms=[2.0, 3.0], eval_ms=[9.0, 9.0])
    write_run(runs, "planner_small", task="small-4ag", algo="planner", seed=0, deliveries=42, team_return=42,
              planner_ms=[4.0, 4.0])
    write_run(runs, "ippo_tiny_0", task="tiny-2ag", algo="ippo", seed=0, deliveries=20, team_return=20,
              eval_ms=[0.1, 0.3])
    write_run(runs, "ippo_tiny_1", task="tiny-2ag", algo="ippo", seed=1, deliveries=10, team_return=10, eval_ms=[0.2, 0.2])
    # no eval/deliveries (a run from before the statistic): the individual reward's team return counts deliveries
    write_run(runs, "ippo_small_0", task="small-4ag", algo="ippo", seed=0, deliveries=None, team_return=8)
    # under the global reward every robot is paid for each delivery: without the statistic it is left out
    write_run(runs, "ippo_small_1", task="small-4ag", algo="ippo", seed=1, deliveries=None, team_return=32,
              reward_type="global")
    loaded, _ = load_runs([runs])
    (figure,) = fleet_figures(loaded, reps=200, seed=0)
    assert figure.episode_length == 500 and set(figure.variants) == {"planner+mask", "ippo+mask"}
    planner = {p.robots: p for p in figure.line("planner+mask")}
    ippo = {p.robots: p for p in figure.line("ippo+mask")}
    assert planner[2].per_robot_step.value == pytest.approx(31 / 1000)
    assert planner[4].per_robot_step.value == pytest.approx(42 / 2000)
    assert ippo[2].values == pytest.approx((20 / 1000, 10 / 1000)) and ippo[2].seeds == (0, 1)
    assert ippo[2].per_robot_step.value == pytest.approx(0.015)
    assert 0.01 <= ippo[2].per_robot_step.low <= 0.015 <= ippo[2].per_robot_step.high <= 0.02
    assert ippo[4].values == pytest.approx((8 / 2000,)) and ippo[4].seeds == (0,)
    # the planner's own clock where it logs one, else the evaluation's; mean over the rows
    assert (planner[2].ms_per_step, planner[4].ms_per_step, ippo[2].ms_per_step) == pytest.approx((2.5, 4.0, 0.2))
    assert ippo[4].ms_per_step is None
    assert figure.bounds == pytest.approx({2: 0.0443, 4: 0.0340}, abs=5e-4)  # docs/planner.md's table

    report = make_report([runs], tmp_path / "report", reps=200)
    out = report.parent
    assert (out / "fleet_throughput_500steps.png").stat().st_size > 0
    assert (out / "fleet_compute_500steps.png").stat().st_size > 0
    text = report.read_text()
    assert "![deliveries per robot-step against robots](fleet_throughput_500steps.png)" in text
    assert "| planner+mask | 2 | 1 | 0.0310 [0.0310, 0.0310] | 70 % | 2.5 |" in text
    with open(out / "fleet.csv", newline="") as handle:
        rows = {(row["variant"], row["robots"]): row for row in csv.DictReader(handle)}
    assert float(rows[("ippo+mask", "2")]["mean"]) == pytest.approx(0.015)


def test_one_fleet_size_draws_no_scale_figure(tmp_path):
    pytest.importorskip("rliable")
    from warehouse_marl.reporting.runs import load_runs
    from warehouse_marl.reporting.scale import fleet_figures

    write_run(tmp_path, "a", task="tiny-2ag", algo="ippo", seed=0, deliveries=3, team_return=3)
    assert fleet_figures(load_runs([tmp_path])[0], reps=10, bounds=False) == []


@pytest.mark.learning
def test_the_scale_study_runs_exports_and_reports_both_figures_at_a_tiny_budget(tmp_path):
    """warehouse-marl-study scale end to end on two rungs, one seed, 0.1 % of the budgets, small batches:
    the runs go outside the working directory (WAREHOUSE_MARL_STUDIES), export takes them, and the
    report draws both scale figures."""
    import os
    import subprocess
    import sys

    pytest.importorskip("rliable")
    from warehouse_marl.reporting.cli import make_report
    from warehouse_marl.studies import export_study

    work, studies = tmp_path / "work", tmp_path / "studies"
    work.mkdir()
    arguments = ["study.seeds=1", "study.budget_scale=0.001", "train.eval_episodes=2", "threads=1", "algo.num_envs=8",
                 "algo.frames_per_batch=400", "study.sections.references.env=[tiny_2ag,small_4ag]",
                 "study.sections.ppo.experiment=[ippo]", "study.sections.ppo.env=[tiny_2ag,small_4ag]",
                 "study.sections.value_decomposition.experiment=[qmix]", "study.sections.value_decomposition.env=[tiny_2ag]",
                 # every other section left out, so a section added to the study does not grow this test
                 *(f"~study.sections.{name}" for name in OmegaConf.load(CONF / "study" / "scale.yaml").study.sections
                   if name not in ("references", "ppo", "value_decomposition"))]
    env = {**os.environ, "WAREHOUSE_MARL_STUDIES": str(studies), "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    result = subprocess.run([sys.executable, "-m", "warehouse_marl.studies", "scale", *arguments], cwd=work,
                            capture_output=True, text=True, timeout=1200, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    sweep = studies / "scale" / "rung_budgets_x0.001"
    runs = sorted(str(path.parent.relative_to(sweep)) for path in sweep.rglob("metrics.csv"))
    assert runs == ["ippo/small_4ag/seed_0", "ippo/tiny_2ag/seed_0", "planner/small_4ag/seed_0",
                    "planner/tiny_2ag/seed_0", "qmix/tiny_2ag/seed_0", "random/small_4ag/seed_0",
                    "random/tiny_2ag/seed_0"]
    config = OmegaConf.load(sweep / "qmix" / "tiny_2ag" / "seed_0" / "config.yaml")
    assert config.run_dir == "." and config.study.section == "value_decomposition" and config.env.state == "concat"
    export_study(sweep, tmp_path / "results" / "scale")
    report = make_report([tmp_path / "results" / "scale"], tmp_path / "results" / "scale" / "report", reps=100)
    assert (report.parent / "fleet_throughput_500steps.png").is_file()
    assert (report.parent / "fleet_compute_500steps.png").is_file()
    with open(report.parent / "fleet.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert {row["variant"] for row in rows} == {"random+mask", "planner+mask", "ippo+mask", "qmix+mask"}
    assert all(float(row["ms_per_step"]) > 0 for row in rows)

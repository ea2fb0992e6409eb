"""results.json in marl-eval's raw-data layout, checked by marl-eval's own ``DiagnoseData.check_data()``
(package id-marl-eval, installed with ``--no-deps``: see pyproject's ``test`` extra)."""
import json
import warnings

import numpy as np
import pytest

from torchrl_damac.analysis.marl_eval import (MarlEvalWarning, algorithm_name, read_marl_eval, to_marl_eval,
                                              write_marl_eval)
from torchrl_damac.analysis.runs import find_runs

diagnose = pytest.importorskip("marl_eval.utils.diagnose_data_errors",
                               reason="pip install --no-deps id-marl-eval==0.0.4 and colorama")

ALL_VALID = {"valid_algorithms": True, "valid_algorithm_names": True, "valid_runs": True, "valid_steps": True,
             "valid_metrics": True}


def _awkward_runs(root, write_run):
    """Two scenarios that differ as the small scale's do: Bottleneck 3 seeds x 5 evaluations, Crossing
    Corridor 2 seeds x 3 evaluations; a method with a comma in its name; a beta only Bottleneck has; one
    Bottleneck run still training (4 evaluations)."""
    rng = np.random.default_rng(0)
    methods = [dict(), dict(beta=0.0), dict(beta=0.0, entropy=0.01),
               dict(algo="maac", beta=0.0, entropy=0.01)]
    for scenario, seeds, evals in (("bottleneck", (0, 1, 2), 5), ("crossing_corridor", (0, 1), 3)):
        for m, kw in enumerate(methods + ([dict(beta=2.0)] if scenario == "bottleneck" else [])):
            for seed in seeds:
                k = evals - 1 if (scenario, m, seed) == ("bottleneck", 0, 2) else evals
                per_episode = rng.normal(size=(k, 4)).round(3).tolist()
                write_run(root, f"{scenario}/{m}/{seed}", np.mean(per_episode, axis=1).tolist(), seed=seed,
                          scenario=scenario, per_episode=per_episode, success=[0.25 * j for j in range(k)],
                          **kw)
    return find_runs(root)


def test_the_checker_is_strict_about_what_we_used_to_write():
    # our old layout's faults: a comma in a name, an algorithm missing from a task, unequal runs and steps
    # across tasks, an "episode" key in every step but not in absolute_metrics
    step = {"step_count": 0, "episode": 0, "return": [1.0]}
    run = {"step_0": step, "absolute_metrics": {"return": [1.0]}}
    raw = {"env": {"a": {"x, y": {"run_0": run}},
                   "b": {"x, y": {"run_0": {**run, "step_1": step}, "run_1": run}, "z": {"run_0": run}}}}
    assert not any(diagnose.DiagnoseData(raw).check_data()["env"].values())


@pytest.mark.parametrize("per_task", [False, True])
def test_what_we_write_passes_marl_evals_checker(tmp_path, write_run, per_task):
    runs = _awkward_runs(tmp_path / "runs", write_run)
    assert "DAMAC (beta=0, entropy 0.01)" in {r.method for r in runs}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MarlEvalWarning)
        path = write_marl_eval(runs, tmp_path / "results.json", per_task=per_task)
    messages = [str(w.message) for w in caught if issubclass(w.category, MarlEvalWarning)]
    raw = json.loads(path.read_text())
    result = diagnose.DiagnoseData(raw).check_data()
    assert result and all(checks == ALL_VALID for checks in result.values()), result
    for env in raw.values():
        for task in env.values():
            assert all("," not in name for name in task)
            for run in (r for algorithm in task.values() for r in algorithm.values()):
                for key, step in run.items():
                    assert set(step) == ({"return", "success"} if key == "absolute_metrics"
                                         else {"step_count", "return", "success"})
    if per_task:  # each task its own environment: nothing need be left out but the unfinished run's tail
        assert sorted(raw) == ["torchrl_damac_bottleneck", "torchrl_damac_crossing_corridor"]
        damac = raw["torchrl_damac_bottleneck"]["bottleneck"]["DAMAC"]
        assert len(damac["run_0"]) == 4 + 1  # 4 steps and absolute_metrics
        assert len(messages) == 5 * 3 - 1  # every other Bottleneck run loses its fifth evaluation
        assert "DAMAC (beta=2)" in raw["torchrl_damac_bottleneck"]["bottleneck"]
    else:  # one environment: the beta only Bottleneck has and its seed 2 are dropped, steps cut to 3
        tasks = raw["torchrl_damac"]
        assert sorted(tasks["bottleneck"]) == sorted(tasks["crossing_corridor"]) == [
            "DAMAC", "DAMAC (beta=0)", "DAMAC (beta=0; entropy 0.01)", "MAAC"]
        assert sorted(tasks["bottleneck"]["DAMAC"]) == ["run_0", "run_1"]
        assert len(tasks["bottleneck"]["MAAC"]["run_0"]) == 3 + 1
        assert any("dropped 'DAMAC (beta=2)' on 'bottleneck'" in m and "crossing_corridor" in m
                   for m in messages)
        assert any("dropped seed(s) [2]" in m for m in messages)


def test_each_step_holds_the_episodes_and_absolute_metrics_the_best_evaluation(tmp_path, write_run):
    per_episode = [[0.0, 2.0], [5.0, 3.0], [3.0, 3.0]]  # means 1, 4, 3: the best is the second
    write_run(tmp_path / "runs", "a", [1.0, 4.0, 3.0], seed=4, per_episode=per_episode,
              success=[0.0, 0.5, 1.0])
    write_run(tmp_path / "runs", "b", [5.0, 7.0, 6.0], algo="coma", beta=0.0, seed=4)  # no eval_episodes.csv
    runs = find_runs(tmp_path / "runs")
    raw = to_marl_eval(runs)
    damac = raw["torchrl_damac"]["bottleneck"]["DAMAC"]["run_4"]
    assert damac["step_1"] == {"step_count": 20000, "return": [5.0, 3.0], "success": [0.5, 0.5]}
    assert damac["absolute_metrics"] == {"return": [5.0, 3.0], "success": [0.5, 0.5]}
    coma = raw["torchrl_damac"]["bottleneck"]["COMA"]["run_4"]
    assert coma["step_0"]["return"] == [5.0] and coma["absolute_metrics"]["return"] == [7.0]
    # the hook for a re-evaluation of the best policy on 10x the episodes
    again = to_marl_eval(runs, absolute=lambda run: {"return": [9.0] * 20, "success": [1.0] * 20})
    assert again["torchrl_damac"]["bottleneck"]["DAMAC"]["run_4"]["absolute_metrics"]["return"] == [9.0] * 20
    path = write_marl_eval(runs, tmp_path / "results.json")
    back = read_marl_eval(path)[("torchrl_damac", "bottleneck", "DAMAC", 4)]
    assert back["return"].tolist() == [1.0, 4.0, 3.0] and back["step_count"].tolist() == [0, 20000, 40000]
    assert back["success"].tolist() == [0.0, 0.5, 1.0] and back["absolute_return"] == 4.0


def test_names_and_duplicates(tmp_path, write_run):
    assert algorithm_name("DAMAC (beta=0, entropy 0.01)") == "DAMAC (beta=0; entropy 0.01)"
    write_run(tmp_path, "a", [1.0], seed=0)
    write_run(tmp_path, "b", [2.0], seed=0)
    with pytest.raises(ValueError, match="two runs of DAMAC on bottleneck with seed 0"):
        to_marl_eval(find_runs(tmp_path))
    runs = find_runs(tmp_path)
    runs[1].method, runs[1].seed = "damac", 1  # one name once lower-cased, as marl-eval does
    with pytest.raises(ValueError, match="get one name"):
        to_marl_eval(runs)

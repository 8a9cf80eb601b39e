"""The results report runs every controller on every path, and the robustness runs unless quick."""

from __future__ import annotations

from offboard.results import (
    CONTROLLERS,
    OTHER_PATHS,
    PERTURBATIONS,
    ROBUST_CONTROLLERS,
    STRAIGHT_OFFSETS,
    episode_tasks,
)


def test_a_quick_report_has_one_episode_per_controller_path_and_offset() -> None:
    tasks = episode_tasks("base", "noisy", seeds=1, quick=True)
    per_controller = 1 + len(STRAIGHT_OFFSETS) + len(OTHER_PATHS)
    assert len(tasks) == len(CONTROLLERS) * per_controller
    assert not [k for k in tasks if k[0] == "robust"]


def test_the_headline_runs_on_the_noise_free_config_and_the_rest_on_the_noisy_one() -> None:
    tasks = episode_tasks("base", "noisy", seeds=2, quick=True)
    assert all(tasks[("eval", c)][2] == "base" for c in CONTROLLERS)
    assert {tasks[k][2] for k in tasks if k[0] != "eval"} == {"noisy"}
    assert {tasks[k][3] for k in tasks if k[0] == "straight"} == {0, 1}  # the seeds


def test_the_full_report_perturbs_the_shipped_policies_and_pi_on_straight_and_sine() -> None:
    tasks = episode_tasks("base", "noisy", seeds=1, quick=False)
    robust = [k for k in tasks if k[0] == "robust"]
    assert len(robust) == len(PERTURBATIONS) * 2 * len(ROBUST_CONTROLLERS)
    assert {k[2] for k in robust} == {"straight", "sine"}
    assert all(tasks[k][5] == PERTURBATIONS[k[1]] for k in robust)

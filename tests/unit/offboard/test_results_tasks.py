"""The results report runs every controller on every path, and the robustness runs unless quick."""

from __future__ import annotations

from pathlib import Path

from offboard.results import (
    CONTROLLERS,
    NAMED_PATHS,
    OTHER_PATHS,
    PERTURBATIONS,
    ROBUST_CONTROLLERS,
    STRAIGHT_OFFSETS,
    episode_tasks,
    seed_policies,
)


def test_a_quick_report_has_one_episode_per_controller_path_and_offset() -> None:
    tasks = episode_tasks("base", "noisy", seeds=1, quick=True)
    per_controller = 1 + len(STRAIGHT_OFFSETS) + len(OTHER_PATHS)
    assert len(tasks) == len(CONTROLLERS) * per_controller
    assert not [k for k in tasks if k[0] == "robust"]


def test_the_full_report_compares_every_controller_on_every_named_path_and_quick_on_straight():
    full = episode_tasks("base", "noisy", seeds=1, quick=False)
    quick = episode_tasks("base", "noisy", seeds=1, quick=True)
    assert {k[1:] for k in full if k[0] == "nominal"} == {
        (p, c) for p in NAMED_PATHS for c in CONTROLLERS
    }
    assert {k[1] for k in quick if k[0] == "nominal"} == {"straight"}


def test_the_nominal_runs_use_the_noise_free_config_and_the_seeded_ones_the_noisy_one() -> None:
    tasks = episode_tasks("base", "noisy", seeds=2, quick=False)
    assert all(tasks[("nominal", p, c)][2] == "base" for c in CONTROLLERS for p in NAMED_PATHS)
    seeded = {"straight", *OTHER_PATHS}
    assert {tasks[k][2] for k in tasks if k[0] in seeded} == {"noisy"}
    assert {tasks[k][3] for k in tasks if k[0] == "straight"} == {0, 1}  # the seeds


def test_the_full_report_perturbs_every_controller_on_straight_and_sine() -> None:
    tasks = episode_tasks("base", "noisy", seeds=1, quick=False)
    robust = [k for k in tasks if k[0] == "robust"]
    assert len(robust) == len(PERTURBATIONS) * 2 * len(ROBUST_CONTROLLERS)
    assert {k[2] for k in robust} == {"straight", "sine"}
    assert all(tasks[k][5] == PERTURBATIONS[k[1]] for k in robust)


def test_the_full_report_runs_every_seed_policy_on_every_scenario_from_its_start() -> None:
    from offboard.path_generator import ValidationScenario

    policies = {"sac-ic": {0: Path("a/sac-ic-s0.onnx"), 4: Path("a/sac-ic-s4.onnx")}}
    scenarios = [ValidationScenario("s", "s.csv", 0.2, 0.1), ValidationScenario("t", "t", 0, 0)]
    tasks = episode_tasks("base", "noisy", 1, False, policies, scenarios)
    seeds = {k: v for k, v in tasks.items() if k[0] == "seed"}
    assert len(seeds) == 4
    assert seeds[("seed", "sac-ic", 4, "s")] == (
        "a/sac-ic-s4.onnx",
        "s.csv",
        "base",
        0,
        0.2,
        None,
        0.1,
    )


def test_a_quick_report_runs_no_seed_policy() -> None:
    policies = {"sac": {0: Path("sac-s0.onnx")}}
    assert not [k for k in episode_tasks("b", "n", 1, True, policies, []) if k[0] == "seed"]


def test_seed_policies_are_found_by_name_and_other_files_are_left_out(tmp_path) -> None:
    for name in ("sac-ic-s1.onnx", "sac-ic-s0.onnx", "sac-s2.onnx", "notes.onnx", "sac-ic-s3.txt"):
        (tmp_path / name).write_bytes(b"x")
    found = seed_policies(tmp_path)
    assert list(found) == ["sac-ic", "sac"]
    assert list(found["sac-ic"]) == [0, 1]
    assert seed_policies(tmp_path / "absent") == {}

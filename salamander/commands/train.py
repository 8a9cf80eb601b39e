"""`salamander train`: SAC or SAC-IC in MuJoCo (Table I defaults), exported to ONNX."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander train`."""
    parser.add_argument(
        "--algo",
        required=True,
        choices=("sac", "sac-ic"),
        help="sac: window observation only; sac-ic: with integral compensation",
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=30_000,
        help="environment steps (control periods) to train, default 30000",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    parser.add_argument(
        "--envs",
        type=int,
        default=None,
        help="envs stepped together, each its own robot and seed (100 * seed + rank); "
        "default: one per core besides the learner's (1 on 2 cores)",
    )
    parser.add_argument(
        "--backend",
        choices=("sb3", "sbx"),
        default=None,
        help="SAC implementation: sbx (JAX, the sbx extra) or sb3 (Stable-Baselines3, torch); "
        "same algorithm and hyperparameters, sbx's updates are faster; the exported ONNX "
        "policy is the same graph either way (default: sbx when installed, else sb3)",
    )
    layout = parser.add_mutually_exclusive_group()
    layout.add_argument(
        "--env-threads",
        type=int,
        default=None,
        metavar="T",
        help="run the envs in the learner's process as one batched env (one compiled "
        "controller call per lane of robots and tick) on T simulation threads, SAC's updates "
        "running while they simulate (default: this, with T = 1, the fastest measured)",
    )
    layout.add_argument(
        "--env-workers",
        type=int,
        default=None,
        metavar="W",
        help="split the envs over W worker processes instead, each stepping its share as one "
        "batched env (e.g. W = cores with --envs 2W)",
    )
    layout.add_argument(
        "--env-processes",
        action="store_true",
        help="run each env in a process of its own instead (SubprocVecEnv)",
    )
    parser.add_argument("--out", required=True, help="run directory (checkpoints, logs, ONNX)")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue from OUT/checkpoint.zip and its replay buffer",
    )
    parser.add_argument(
        "--learning-starts",
        type=int,
        default=1000,
        help="random-action steps before the first update (default 1000)",
    )
    parser.add_argument(
        "--eval-every",
        type=int,
        default=2500,
        help="evaluate the exported policy every N steps, 0 = never (default 2500)",
    )
    parser.add_argument(
        "--eval-paths",
        default="straight,straight-offset,validation-curve",
        help="comma-separated scenarios of the periodic evaluation (they choose best.onnx): "
        "straight (the bar), straight-offset (start 0.2 m off), validation-curve (a sine none of "
        "the results use), validation (every path of the committed validation set, "
        "offboard/validation/)",
    )
    parser.add_argument(
        "--eval-inline",
        action="store_true",
        help="run the periodic evaluation in the learner process (default: a worker process, "
        "so learning goes on while it runs)",
    )
    parser.add_argument(
        "--actor-average",
        type=float,
        default=0.001,
        help="evaluate and export a Polyak average of the actor with this tau per update; "
        "0 = the live actor (default 0.001)",
    )
    parser.add_argument(
        "--no-randomization",
        action="store_true",
        help="train on the nominal robot and a perfect mocap",
    )
    parser.add_argument(
        "--config", default=None, help="planner config YAML (default: offboard/planner.yaml)"
    )
    parser.add_argument(
        "--learning-rate",
        type=float,
        default=2e-3,
        help="SAC learning rate (Table I: 2e-3; e.g. lower to fine-tune on --resume)",
    )
    parser.add_argument(
        "--no-mirror", action="store_true", help="do not also store left-right mirrored transitions"
    )
    parser.add_argument(
        "--start-offset",
        type=float,
        default=None,
        help="training episodes start up to this far (m) left or right of the path "
        "(default: EpisodeConfig, 0.3)",
    )
    parser.add_argument(
        "--start-yaw",
        type=float,
        default=None,
        help="training episodes start with up to this heading error (rad) "
        "(default: EpisodeConfig, 0.3)",
    )
    parser.add_argument(
        "--paths",
        choices=("straight", "generated"),
        default=None,
        help="training paths: straight (the paper's straight lines) or generated (the path "
        "generator's families: arcs, S-curves, corners, spirals, splines; "
        "offboard/path_generator.py) (default: EpisodeConfig, straight)",
    )
    parser.add_argument(
        "--path-length",
        metavar="LO,HI",
        default=None,
        help="training paths' length range (m): the straight lines' or, with --paths "
        "generated, the generated paths' (default: EpisodeConfig 1.5,3; PathGeneratorConfig 2,4)",
    )
    parser.add_argument(
        "--max-steps",
        type=int,
        default=None,
        help="control periods before an episode is cut off (default: EpisodeConfig, 600); "
        "raise it with --path-length for longer paths",
    )
    parser.add_argument(
        "--observation-version",
        type=int,
        choices=(2, 3),
        default=None,
        help="observation layout (docs/observation.md): 2, the paper's eq. 4-5 sums; 3, the "
        "integral of the cross-track error to the path (default: the config's "
        "highlevel.observation.version)",
    )
    from offboard.controllers.residual import NO_PRIOR, PRIORS

    parser.add_argument(
        "--prior",
        choices=(NO_PRIOR, *PRIORS),
        default=None,
        help="none: the policy outputs the command; pure-pursuit, pure-pursuit-integral: it "
        "outputs a bounded correction added to that controller's command (a residual policy, "
        "offboard/controllers/residual.py; pure-pursuit-integral adds a designed integral of "
        "the cross-track error) (default: ActionRanges, none)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _episode(args: argparse.Namespace) -> Any:
    """The EpisodeConfig of the episode flags (``--start-offset``, ``--start-yaw``,
    ``--max-steps``, ``--paths``, ``--path-length``); a ValueError names the flag and its allowed
    range (the config classes' own bounds)."""
    from dataclasses import fields, replace

    from offboard.path_generator import PathGeneratorConfig
    from offboard.training.env import EpisodeConfig

    episode = EpisodeConfig()
    bounds = {f.name: f.metadata for f in fields(EpisodeConfig)}  # the ranges live there only
    for flag, value, name in (
        ("--start-offset", args.start_offset, "start_offset_m"),
        ("--start-yaw", args.start_yaw, "start_yaw_rad"),
        ("--max-steps", args.max_steps, "max_steps"),
    ):
        if value is None:
            continue
        lo, hi = bounds[name]["lo"], bounds[name]["hi"]
        if not lo <= value <= hi:
            raise ValueError(f"{flag} must be in [{lo:g}, {hi:g}], got {value}")
        episode = replace(episode, **{name: value})
    if args.paths is not None:
        episode = replace(episode, paths=args.paths)
    if args.path_length is None:
        return episode
    try:
        lo, hi = (float(v) for v in args.path_length.split(","))
    except ValueError:
        raise ValueError(
            f"--path-length must be LO,HI in metres, got {args.path_length!r}"
        ) from None
    generated = episode.paths == "generated"
    owner, name = (
        (PathGeneratorConfig, "length_m") if generated else (EpisodeConfig, "path_length_m")
    )
    meta = {f.name: f.metadata for f in fields(owner)}[name]
    if not (meta["lo"] <= lo <= hi <= meta["hi"]):
        raise ValueError(
            f"--path-length must be LO,HI with {meta['lo']:g} <= LO <= HI <= {meta['hi']:g} m, "
            f"got {args.path_length!r}"
        )
    if generated:
        return replace(episode, generator=replace(episode.generator, length_m=[lo, hi]))
    return replace(episode, path_length_m=[lo, hi])


def run(args: argparse.Namespace) -> int:
    """Train, export, and print a JSON summary."""
    from dataclasses import replace
    from pathlib import Path

    from offboard.controllers.residual import NO_PRIOR
    from offboard.simulated_config import load_simulated_config
    from offboard.training.env import ActionRanges
    from offboard.training.randomization import NOMINAL, SHIPPED
    from offboard.training.train import (
        EVAL_SCENARIOS,
        TABLE_I,
        VALIDATION_GROUP,
        TrainOptions,
        summarize_curve,
        train,
    )

    for flag, value, lo in (
        ("--steps", args.steps, 1),
        ("--envs", 1 if args.envs is None else args.envs, 1),
        ("--env-threads", 1 if args.env_threads is None else args.env_threads, 1),
        ("--env-workers", 1 if args.env_workers is None else args.env_workers, 1),
        ("--learning-starts", args.learning_starts, 0),
        ("--eval-every", args.eval_every, 0),
    ):
        if value < lo:
            print(f"salamander train: {flag} must be >= {lo}, got {value}", file=sys.stderr)
            return 2
    scenarios = tuple(p for p in args.eval_paths.split(",") if p)
    unknown = [p for p in scenarios if p not in (*EVAL_SCENARIOS, VALIDATION_GROUP)]
    if unknown:
        print(
            f"salamander train: --eval-paths: unknown scenario {', '.join(unknown)}; "
            f"use {', '.join((*EVAL_SCENARIOS, VALIDATION_GROUP))}",
            file=sys.stderr,
        )
        return 2
    if not 0.0 <= args.actor_average <= 1.0:
        print(
            f"salamander train: --actor-average must be in [0, 1], got {args.actor_average}",
            file=sys.stderr,
        )
        return 2
    try:
        episode = _episode(args)
    except ValueError as exc:
        print(f"salamander train: {exc}", file=sys.stderr)
        return 2
    backend = args.backend
    state_file = Path(args.out) / "state.json"
    if backend is None and args.resume and state_file.exists():
        # A resumed run keeps the backend it was trained with unless told otherwise.
        backend = json.loads(state_file.read_text()).get("backend", "sb3")
    cfg = load_simulated_config(args.config)
    if args.observation_version is not None:
        hl = cfg.highlevel
        obs = replace(hl.observation, version=args.observation_version)
        cfg = replace(cfg, highlevel=replace(hl, observation=obs))
    actions = ActionRanges()
    if args.prior not in (None, NO_PRIOR):
        from hal.robot import load_robot
        from onboard.locomotion.config import load_locomotion_config

        actions = ActionRanges.for_prior(args.prior, load_locomotion_config(load_robot()).limits)
    opts = TrainOptions(
        episode=episode,
        actions=actions,
        algo=args.algo,
        steps=args.steps,
        seed=args.seed,
        envs=args.envs,
        env_threads=1 if args.env_threads is None else args.env_threads,
        env_workers=args.env_workers,
        env_processes=args.env_processes,
        **({} if backend is None else {"backend": backend}),
        out=Path(args.out),
        resume=args.resume,
        learning_starts=args.learning_starts,
        eval_every=args.eval_every,
        eval_paths=scenarios,
        eval_in_worker=not args.eval_inline,
        actor_average_tau=args.actor_average or None,
        randomize=NOMINAL if args.no_randomization else SHIPPED,
        progress=not args.no_progress,
        mirror=not args.no_mirror,
        hyper={**TABLE_I, "learning_rate": args.learning_rate},
        command="salamander train " + shlex.join(sys.argv[sys.argv.index("train") + 1 :])
        if "train" in sys.argv
        else "salamander train",
    )
    res = train(cfg, opts)
    summary = {
        "policy": str(res.policy),
        "best": str(res.best) if res.best else None,
        "timesteps": res.timesteps,
        "wall_s": round(res.wall_s, 1),
        "first_bar": res.state.get("first_bar"),
        "best_eval": res.state.get("best_eval"),
        "curve": summarize_curve(Path(args.out) / "learning_curve.csv"),
    }
    print(json.dumps(summary, indent=2, default=str))
    return 0

"""SAC / SAC-IC training with Stable-Baselines3 and the paper's Table I hyper-parameters.

Writes to ``out``: learning_curve.csv/.png, eval.csv (periodic evaluation of the exported policy),
checkpoint.zip + replay.pkl + state.json (``resume``), policy.onnx (final) and best.onnx (best
periodic evaluation).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from offboard.controllers.residual import NO_PRIOR
from offboard.simulated_config import SimulatedOffboardConfig
from offboard.training.backends import default_backend
from offboard.training.env import ActionRanges, EpisodeConfig, SalamanderPathEnv
from offboard.training.randomization import SHIPPED, DomainRandomization
from typedconfig import ConfigError

#: Table I of the paper.
TABLE_I = {
    "gamma": 0.99,
    "learning_rate": 2e-3,
    "net_arch": [32, 32, 32],
    "activation": "relu",
    "batch_size": 64,
    "target_entropy": -3.0,
    "tau": 0.005,
    "buffer_size": 1_000_000,
}

#: Scenarios of the periodic evaluation (:func:`_validation_scenarios`).
EVAL_SCENARIOS = ("straight", "straight-offset", "validation-curve")
#: A scenario group besides the named ones: every path of the committed validation set
#: (offboard/validation/), each reported under its file's stem.
VALIDATION_GROUP = "validation"


@dataclass
class TrainOptions:
    """One training run (defaults: Table I, shipped randomization)."""

    algo: str = "sac-ic"
    steps: int = 30_000
    seed: int = 0
    envs: int | None = None  # None: default_envs()
    # Where the envs run (offboard/training/vec_env.py), SAC's updates overlapping their
    # simulation in each case. By default all of them in the learner's process as one
    # BatchedPathVecEnv on env_threads threads (the fastest measured on 2 cores, docs/training.md);
    # env_workers: split over that many worker processes instead (WorkerVecEnv); env_processes:
    # one SubprocVecEnv process per env.
    env_threads: int = 1
    env_workers: int | None = None
    env_processes: bool = False
    # The SAC implementation (offboard/training/backends.py): sbx when installed, else sb3.
    backend: str = field(default_factory=default_backend)
    out: Path = Path("runs/sac-ic")
    resume: bool = False
    learning_starts: int = 1000
    eval_every: int = 2500
    eval_paths: tuple[str, ...] = EVAL_SCENARIOS
    eval_in_worker: bool = True  # periodic evaluation in its own process, beside learning
    checkpoint_every: int = 10_000
    randomize: DomainRandomization = field(default_factory=lambda: SHIPPED)
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    actions: ActionRanges = field(default_factory=ActionRanges)
    progress: bool = True
    mirror: bool = True  # store mirrored transitions too (offboard/training/buffer.py)
    # Evaluate and export a Polyak average of the actor (offboard/training/averaging.py); None
    # exports the live actor.
    actor_average_tau: float | None = 0.001
    command: str = ""
    hyper: dict[str, Any] = field(default_factory=lambda: dict(TABLE_I))


@dataclass
class TrainResult:
    """What a run produced: final and best policy files, steps, wall time, training state."""

    policy: Path
    best: Path | None
    timesteps: int
    wall_s: float
    state: dict


def default_envs() -> int:
    """Envs by default: one per core besides the learner's.

    The learner's updates (one per transition) are the longest part of a step, so more envs than
    the other cores can run only wait for it; with the updates overlapping the simulation, one env
    on 2 cores takes about as long as two, and learns exactly as the single-env protocol that the
    shipped policies were trained with.
    """
    return max(1, len(os.sched_getaffinity(0)) - 1)


def _make_env(
    cfg: SimulatedOffboardConfig, opts: TrainOptions, rank: int, monitor: bool = True
):  # -> Callable[[], gym.Env]
    def build():
        from stable_baselines3.common.monitor import Monitor

        env = SalamanderPathEnv(
            cfg,
            opts.algo == "sac-ic",
            opts.randomize,
            opts.seed * 100 + rank,
            "straight",
            opts.episode,
            opts.actions,
        )
        return Monitor(env, info_keywords=MONITOR_KEYS) if monitor else env

    return build


#: Episode info the monitors log besides return and length.
MONITOR_KEYS = ("reason",)


def _vec_env(cfg: SimulatedOffboardConfig, opts: TrainOptions):  # -> VecEnv
    """The training's VecEnv (see TrainOptions): one batched env in the learner's process
    (default), worker processes each batching its share, or one process per env; SAC's updates
    run while the envs simulate (offboard/training/overlap.py)."""
    from stable_baselines3.common.vec_env import SubprocVecEnv, VecMonitor

    from offboard.training.overlap import OverlappedVecEnv
    from offboard.training.vec_env import BatchedPathVecEnv, WorkerVecEnv

    if opts.env_processes and opts.env_workers is not None:
        raise ValueError("choose env processes or env workers, not both")
    if opts.env_processes:
        return OverlappedVecEnv(SubprocVecEnv([_make_env(cfg, opts, r) for r in range(opts.envs)]))
    fns = [_make_env(cfg, opts, r, monitor=False) for r in range(opts.envs)]
    if opts.env_workers is not None:
        venv = WorkerVecEnv(fns, workers=opts.env_workers)
    else:
        venv = BatchedPathVecEnv(fns, threads=opts.env_threads)
    return OverlappedVecEnv(VecMonitor(venv, info_keywords=MONITOR_KEYS))


def _validation_scenarios(hl: Any) -> dict[str, tuple[Any, float, float]]:
    """The periodic evaluation's scenarios: name -> (path, start offset left of it (m), start yaw).

    "straight" is the straight-path bar; the curve is one no result in docs/results.md uses, so
    choosing the snapshot never looks at the sine, circle or figure-8 that the results report. The
    committed validation set (offboard/validation/) adds one scenario per path, named by its file.
    """
    from dataclasses import replace

    from offboard.path_generator import validation_scenarios
    from offboard.paths import make_path

    gentle = replace(hl.path, sine_amplitude=0.15, sine_wavelength=2.0, sine_length=4.0)
    straight = make_path("straight", hl.path.spacing, hl.path)
    out = {
        "straight": (straight, 0.0, 0.0),
        "straight-offset": (straight, 0.2, 0.0),
        "validation-curve": (make_path("sine", hl.path.spacing, gentle), 0.0, 0.0),
    }
    for v in validation_scenarios():
        out[v.name] = (
            make_path(v.path_file, hl.path.spacing, hl.path),
            v.start_offset_m,
            v.start_yaw_rad,
        )
    return out


def expand_scenarios(names: tuple[str, ...]) -> tuple[str, ...]:
    """``names`` with the validation group replaced by the validation set's scenario names."""
    from offboard.path_generator import validation_scenarios

    out: list[str] = []
    for n in names:
        if n == VALIDATION_GROUP:
            out.extend(v.name for v in validation_scenarios())
        else:
            out.append(n)
    return tuple(dict.fromkeys(out))


def _checked_scenarios(hl: Any, names: tuple[str, ...]) -> dict[str, tuple[Any, float, float]]:
    scenarios = _validation_scenarios(hl)
    unknown = [n for n in names if n not in scenarios]
    if unknown:
        raise ValueError(
            f"unknown evaluation scenario {unknown}; known: {', '.join(scenarios)}, "
            f"{VALIDATION_GROUP}"
        )
    return scenarios


def _evaluator(cfg: SimulatedOffboardConfig, names: tuple[str, ...]):
    """A function: ONNX file -> {scenario: `salamander eval` summary} on the nominal robot."""
    from offboard.controllers.onnx_policy import OnnxPolicy
    from offboard.evaluation import run_episode, start_beside
    from simulation.lockstep import LockstepRobot

    scenarios = _checked_scenarios(cfg.highlevel, names)
    sim = LockstepRobot("salamander")

    def evaluate(onnx_path: Path) -> dict[str, dict]:
        ctrl = OnnxPolicy(cfg, sim.controller.limits, path=onnx_path)
        return {
            name: run_episode(
                sim, path, ctrl, cfg, seed=0, start=start_beside(path, off, yaw)
            ).summary()
            for name, (path, off, yaw) in ((n, scenarios[n]) for n in names)
        }

    return evaluate


def train(cfg: SimulatedOffboardConfig, opts: TrainOptions) -> TrainResult:
    """Train (or resume) SAC / SAC-IC and export the policies to ONNX."""
    import torch

    from offboard.training.backends import (
        check_backend,
        device_kwargs,
        policy_kwargs,
        sac_class,
        torch_actor,
    )
    from offboard.training.callbacks import TrainingMonitor, plot_learning_curve
    from offboard.training.eval_worker import EvalWorker, InlineEval
    from offboard.training.export import export_actor
    from offboard.training.overlap import OverlappedVecEnv, overlap_updates

    if opts.algo not in ("sac", "sac-ic"):
        raise ValueError(f"unknown algorithm {opts.algo!r}; use sac or sac-ic")
    SAC = sac_class(check_backend(opts.backend))
    torch.set_num_threads(1)  # tiny nets: threads only add wake-up latency (FACTS.md)
    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    integral = opts.algo == "sac-ic"
    n_envs = default_envs() if opts.envs is None else opts.envs
    opts = dataclasses.replace(opts, envs=n_envs)
    venv = _vec_env(cfg, opts)
    h = opts.hyper
    state: dict = {}
    ckpt = out / "checkpoint.zip"
    if opts.resume and ckpt.exists():
        state = (
            json.loads((out / "state.json").read_text()) if (out / "state.json").exists() else {}
        )
        # A run resumes only as it was trained: the same SAC backend and the same prior.
        for flag, key, default, want in (
            ("--backend", "backend", "sb3", opts.backend),
            ("--prior", "prior", NO_PRIOR, opts.actions.prior),
        ):
            saved = state.get(key, default)
            if saved != want:
                venv.close()
                raise ConfigError(
                    flag,
                    "",
                    f"the run in {out} was trained with {flag} {saved}; resume it with {flag} {saved}",
                )
        model = SAC.load(ckpt, env=venv, **device_kwargs(opts.backend))
        if (out / "replay.pkl").exists():
            model.load_replay_buffer(out / "replay.pkl")
            saved = model.replay_buffer.n_envs
            if saved != opts.envs:
                venv.close()
                raise ConfigError(
                    "--envs",
                    "",
                    f"the run in {out} stored its replay buffer with --envs {saved}; "
                    f"resume it with --envs {saved}",
                )
        if model.learning_rate != h["learning_rate"]:  # e.g. a lower rate to fine-tune
            model.learning_rate = h["learning_rate"]
            model._setup_lr_schedule()
    else:
        for stale in ("learning_curve.csv", "eval.csv", "state.json"):
            (out / stale).unlink(missing_ok=True)
        buffer_class, buffer_kwargs = None, None
        if opts.mirror:
            if opts.actions.spine[0] != -opts.actions.spine[1]:
                raise ValueError("mirroring needs a symmetric spine range; use mirror=False")
            from offboard.training.buffer import MirroredReplayBuffer, mirror_indices

            buffer_class = MirroredReplayBuffer
            buffer_kwargs = {
                "mirror_y": mirror_indices(
                    cfg.highlevel.window.n, integral, cfg.highlevel.observation.version
                )
            }
        model = SAC(
            "MlpPolicy",
            venv,
            learning_rate=h["learning_rate"],
            buffer_size=h["buffer_size"],
            learning_starts=opts.learning_starts,
            batch_size=h["batch_size"],
            tau=h["tau"],
            gamma=h["gamma"],
            train_freq=1,
            gradient_steps=-1,  # one update per collected transition, whatever --envs
            replay_buffer_class=buffer_class,
            replay_buffer_kwargs=buffer_kwargs,
            ent_coef="auto",
            target_entropy=h["target_entropy"],
            policy_kwargs=policy_kwargs(opts.backend, h["net_arch"]),
            seed=opts.seed,
            **device_kwargs(opts.backend),
            verbose=0,
        )
    if isinstance(venv, OverlappedVecEnv):
        overlap_updates(model, venv)
    else:
        model.gradient_steps = -1  # one update per collected transition, whatever --envs
    state.setdefault("command", opts.command)
    state.setdefault("algo", opts.algo)
    state.setdefault("backend", opts.backend)
    state.setdefault("hyper", h)
    state.setdefault("randomization", opts.randomize.as_dict())
    state.setdefault("mirror", opts.mirror)
    state.setdefault("prior", opts.actions.prior)
    state.setdefault("actor_average_tau", opts.actor_average_tau)
    average = None
    if state["actor_average_tau"] is not None:
        from offboard.training.averaging import ActorAverage, JaxActorAverage

        tau = float(state["actor_average_tau"])
        average = (
            JaxActorAverage(model, tau)
            if opts.backend == "sbx"
            else ActorAverage(torch_actor(model), tau)
        )
        if opts.resume and (out / "actor_average.pt").exists():
            average.load(out / "actor_average.pt")
    state["runs"] = [*state.get("runs", []), {"command": opts.command, "steps": opts.steps}]
    done_before = int(model.num_timesteps)
    wall_before = float(state.get("wall_s", 0.0))
    extra = {
        "training_command": " && ".join(r["command"] for r in state["runs"]),
        "training_algo": opts.algo,
        "hyperparameters": h,
        "randomization": opts.randomize.as_dict(),
        "mirrored_replay": state.get("mirror", opts.mirror),
        "actor_average_tau": state["actor_average_tau"],
        "episode": {
            "start_offset_m": opts.episode.start_offset_m,
            "start_yaw_rad": opts.episode.start_yaw_rad,
            "path_length_m": opts.episode.path_length_m,
            "failure_penalty": opts.episode.failure_penalty,
            "paths": opts.episode.paths,
            **(
                {"generator": dataclasses.asdict(opts.episode.generator)}
                if opts.episode.paths == "generated"
                else {}
            ),
        },
        "reward": dataclasses.asdict(cfg.highlevel.reward),
    }

    def export(m: Any, path: Path) -> Path:
        meta = {**extra, "training_steps": str(int(m.num_timesteps))}
        actor = average.actor if average is not None else torch_actor(m)
        return export_actor(m, path, cfg, integral, opts.actions, meta, actor)

    evaluate = None
    if opts.eval_every and opts.eval_paths:
        names = expand_scenarios(opts.eval_paths)
        build = functools.partial(_evaluator, cfg, names)
        _checked_scenarios(cfg.highlevel, names)  # fail here, not in the worker
        evaluate = EvalWorker(build) if opts.eval_in_worker else InlineEval(build)
    monitor = TrainingMonitor(
        out,
        done_before + opts.steps,
        wall_before,
        evaluate,
        export,
        opts.eval_every,
        opts.checkpoint_every,
        state,
        opts.progress,
        average,
    )
    remaining = max(0, opts.steps)
    t0 = time.perf_counter()
    try:
        model.learn(
            remaining, callback=monitor, reset_num_timesteps=not opts.resume, progress_bar=False
        )
        monitor.save_checkpoint()
    finally:
        venv.close()
        if evaluate is not None:
            evaluate.close()
    wall = wall_before + time.perf_counter() - t0
    state["wall_s"] = round(wall, 1)
    (out / "state.json").write_text(json.dumps(state, indent=2, default=str))
    policy = export(model, out / "policy.onnx")
    plot_learning_curve(
        out / "learning_curve.csv",
        out / "learning_curve.png",
        f"{opts.algo.upper()} on straight paths (episode reward)",
    )
    best = out / "best.onnx"
    return TrainResult(
        policy, best if best.exists() else None, int(model.num_timesteps), wall, state
    )


def summarize_curve(csv_path: Path) -> dict:
    """Episodes, mean reward of the first and last 20 episodes, and their end reasons."""
    import csv

    with Path(csv_path).open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {"episodes": 0}
    r = np.array([float(x["reward"]) for x in rows])
    reasons: dict[str, int] = {}
    for x in rows[-50:]:
        reasons[x["reason"] or "other"] = reasons.get(x["reason"] or "other", 0) + 1
    return {
        "episodes": len(rows),
        "reward_first20": round(float(r[:20].mean()), 2),
        "reward_last20": round(float(r[-20:].mean()), 2),
        "end_reasons_last50": reasons,
    }

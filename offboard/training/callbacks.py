"""Training callbacks: learning curve (CSV + Fig. 4 style PNG), progress bar, checkpoints, and a
periodic evaluation of the exported policy on the `salamander eval` paths."""

from __future__ import annotations

import csv
import json
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

#: The straight-path bar a policy must meet: completed, rms <= 0.05 m, |mean| <= 0.015 m.
BAR_RMS_M = 0.05
BAR_MEAN_M = 0.015
PLAIN_EVERY_S = 30.0  # without a terminal: one progress line this often

CURVE_FIELDS = ("timesteps", "episode", "reward", "length", "reason", "wall_s")
EVAL_FIELDS = (
    "timesteps",
    "wall_s",
    "path",
    "completed",
    "rms_cross_track_m",
    "mean_cross_track_m",
    "max_cross_track_m",
    "duration_s",
    "passes_bar",
)


def passes_bar(summary: dict) -> bool:
    """Whether one straight-path result meets the straight-path bar."""
    return (
        bool(summary["completed"])
        and summary["rms_cross_track_m"] <= BAR_RMS_M
        and abs(summary["mean_cross_track_m"]) <= BAR_MEAN_M
    )


class _Csv:
    def __init__(self, path: Path, fields: tuple[str, ...]) -> None:
        new = not path.exists()
        self._f = path.open("a", newline="")
        self._w = csv.DictWriter(self._f, fieldnames=fields)
        if new:
            self._w.writeheader()

    def write(self, row: dict) -> None:
        self._w.writerow(row)
        self._f.flush()

    def close(self) -> None:
        self._f.close()


class TrainingMonitor(BaseCallback):
    """Learning curve, progress bar, checkpoints and periodic evaluation in one callback."""

    def __init__(
        self,
        out: Path,
        total_steps: int,
        wall_before: float,
        evaluate: Any,
        export: Callable[[Any, Path], Path],
        eval_every: int,
        checkpoint_every: int,
        state: dict,
        progress: bool = True,
        average: Any = None,
    ) -> None:
        super().__init__()
        self.average = average  # ActorAverage or None: updated after every gradient step
        # EvalWorker / InlineEval (offboard/training/eval_worker.py) or None
        self.out = out
        self.total = total_steps
        self.wall_before = wall_before
        self.evaluate = evaluate
        self.export = export
        self.eval_every = eval_every
        self.checkpoint_every = checkpoint_every
        self.state = state
        self.show_progress = progress
        self._t0 = 0.0
        self._episodes = int(state.get("episodes", 0))
        self._next_eval = 0
        self._next_ckpt = 0
        self._bar: Any = None
        self._recent: list[float] = []

    @property
    def wall_s(self) -> float:
        """Training wall time so far (s), including earlier runs of a resumed training."""
        return self.wall_before + time.perf_counter() - self._t0

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()
        self._curve = _Csv(self.out / "learning_curve.csv", CURVE_FIELDS)
        self._evals = _Csv(self.out / "eval.csv", EVAL_FIELDS)
        n = self.num_timesteps
        self._next_eval = (n // self.eval_every + 1) * self.eval_every if self.eval_every else 0
        self._next_ckpt = (n // self.checkpoint_every + 1) * self.checkpoint_every
        if self.show_progress:
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self._bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.completed}/{task.total} steps"),
                TimeRemainingColumn(),
                TextColumn("{task.fields[info]}"),
            )
            self._bar.start()
            self._task = self._bar.add_task("train", total=self.total, completed=n, info="")
            self._plain_t = -PLAIN_EVERY_S
            self._start_steps = n

    def _on_step(self) -> bool:
        if self.average is not None and self.num_timesteps > self.model.learning_starts:
            # gradient_steps=-1: one update per collected transition, n_envs per callback step.
            self.average.follow(self.model, self.model.n_envs)
        for info in self.locals.get("infos", []):
            ep = info.get("episode")
            if ep is None:
                continue
            self._episodes += 1
            self._recent = ([*self._recent, float(ep["r"])])[-20:]
            self._curve.write(
                {
                    "timesteps": self.num_timesteps,
                    "episode": self._episodes,
                    "reward": round(float(ep["r"]), 4),
                    "length": int(ep["l"]),
                    "reason": info.get("reason", ""),
                    "wall_s": round(self.wall_s, 1),
                }
            )
        if self._bar is not None:
            mean = f"reward(20) {np.mean(self._recent):.1f}" if self._recent else ""
            self._bar.update(self._task, completed=self.num_timesteps, info=mean)
            self._plain_line(mean)
        if self.eval_every and self.num_timesteps >= self._next_eval:
            self._next_eval += self.eval_every
            self._submit_eval()
        if self.evaluate is not None:
            for tag, results in self.evaluate.ready():
                self._record_eval(tag, results)
        if self.num_timesteps >= self._next_ckpt:
            self._next_ckpt += self.checkpoint_every
            self.save_checkpoint()
        return True

    def _plain_line(self, info: str) -> None:
        """Without a terminal the bar is not drawn: a plain line every PLAIN_EVERY_S instead."""
        if self._bar is None or self._bar.console.is_terminal:
            return
        now = time.perf_counter()
        if now - self._plain_t < PLAIN_EVERY_S:
            return
        self._plain_t = now
        done = self.num_timesteps - self._start_steps
        left = self.total - self.num_timesteps
        el = now - self._t0
        eta = f"{left * el / done / 60:.1f} min" if done > 0 else "?"
        print(
            f"train: {self.num_timesteps}/{self.total} steps, {el / 60:.1f} min, ETA {eta} {info}",
            file=sys.stderr,
            flush=True,
        )

    def _submit_eval(self) -> None:
        if self.evaluate is None:
            return
        # One file per snapshot: it must not change while the worker evaluates it.
        onnx_path = self.export(self.model, self.out / f"eval_{self.num_timesteps}.onnx")
        self.evaluate.submit(onnx_path, (self.num_timesteps, round(self.wall_s, 1), onnx_path))

    def _record_eval(self, tag: tuple[int, float, Path], results: dict[str, dict]) -> None:
        """Log one snapshot's results; keep it as best.onnx when it scores best so far."""
        timesteps, wall_s, onnx_path = tag
        score = 0.0
        for path, s in results.items():
            ok = passes_bar(s) if path == "straight" else bool(s["completed"])
            self._evals.write(
                {
                    "timesteps": timesteps,
                    "wall_s": wall_s,
                    "path": path,
                    "completed": s["completed"],
                    "rms_cross_track_m": round(s["rms_cross_track_m"], 5),
                    "mean_cross_track_m": round(s["mean_cross_track_m"], 5),
                    "max_cross_track_m": round(s["max_cross_track_m"], 5),
                    "duration_s": round(s["duration_s"], 2),
                    "passes_bar": ok,
                }
            )
            # Lower is better; an incomplete run counts as the corridor width.
            score += (
                s["rms_cross_track_m"] + abs(s["mean_cross_track_m"]) if s["completed"] else 1.0
            )
        straight = results.get("straight")
        if straight is not None and not passes_bar(straight):
            score += 1.0  # the straight-path bar comes first
        if straight is not None and passes_bar(straight) and "first_bar" not in self.state:
            # The episode's own wall_s would shadow the training wall time: keep both, named.
            self.state["first_bar"] = {
                **straight,
                "episode_wall_s": straight.get("wall_s"),
                "timesteps": timesteps,
                "wall_s": wall_s,
            }
        best = self.state.get("best_score")
        if best is None or score < best:
            self.state["best_score"] = score
            self.state["best_timesteps"] = timesteps
            self.state["best_eval"] = results
            shutil.copyfile(onnx_path, self.out / "best.onnx")
        self._save_state()

    def _save_state(self) -> None:
        self.state["timesteps"] = self.num_timesteps
        self.state["episodes"] = self._episodes
        self.state["wall_s"] = round(self.wall_s, 1)
        (self.out / "state.json").write_text(json.dumps(self.state, indent=2, default=str))

    def save_checkpoint(self) -> None:
        """Model, replay buffer and state, enough for ``--resume``."""
        self.model.save(self.out / "checkpoint.zip")
        self.model.save_replay_buffer(self.out / "replay.pkl")
        if self.average is not None:
            self.average.save(self.out / "actor_average.pt")
        self._save_state()

    def _on_training_end(self) -> None:
        if self.evaluate is not None:
            for tag, results in self.evaluate.drain():
                self._record_eval(tag, results)
        if self._bar is not None:
            self._bar.stop()
        self._curve.close()
        self._evals.close()
        self._save_state()


def plot_learning_curve(csv_path: Path, out: Path, title: str) -> None:
    """Episode reward vs environment steps, with a moving average (the paper's Fig. 4)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, rewards = [], []
    with csv_path.open() as f:
        for row in csv.DictReader(f):
            steps.append(int(row["timesteps"]))
            rewards.append(float(row["reward"]))
    fig, ax = plt.subplots(figsize=(7, 3.8))
    if steps:
        ax.plot(steps, rewards, ".", ms=3, alpha=0.4, label="episode reward")
        k = max(1, min(20, len(rewards) // 5))
        avg = np.convolve(rewards, np.ones(k) / k, mode="valid")
        ax.plot(steps[k - 1 :], avg, lw=2, label=f"moving average ({k} episodes)")
    ax.set_xlabel("environment steps (control periods of 0.1 s)")
    ax.set_ylabel("episode reward")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)

"""What `salamander eval --video` costs: the lockstep loop with and without the offscreen video
hook, side by side, against the time spent rendering and encoding frames.

    python benchmarks/bench_video.py [--seconds 10] [--size 320x240] [--fps 10] [--repeat 3] [--no-save]

Writes ``video`` into benchmarks/results.json: medians over ``--repeat`` runs of the wall time
without video, with video, and of the rendering time, and the ratio (wall with video - rendering)
/ wall without video (1.0: the video slows the loop by exactly what rendering costs).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from simulation.video import choose_gl_backend

BACKEND = choose_gl_backend()

from benchmarks.common import merge  # noqa: E402
from offboard.evaluation import evaluate  # noqa: E402
from offboard.paths import make_path  # noqa: E402
from offboard.simulated_config import load_simulated_config  # noqa: E402
from simulation.video import VideoWriter  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--fps", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-save", action="store_true")
    a = ap.parse_args()
    w, h = (int(v) for v in a.size.split("x"))
    cfg = load_simulated_config()
    path = make_path("straight", cfg.highlevel.path.spacing, cfg.highlevel.path)
    plain, filmed, render, frames = [], [], [], 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.repeat):  # interleaved, so load changes hit both alike
            plain.append(evaluate("straight", "pi", cfg, seconds_max=a.seconds).wall_s)
            hook = VideoWriter(Path(tmp) / f"run{i}.mp4", path.points, width=w, height=h, fps=a.fps)
            try:
                res = evaluate(
                    "straight", "pi", cfg, seconds_max=a.seconds, driver_kwargs={"step_hook": hook}
                )
            finally:
                hook.close()
            filmed.append(res.wall_s)
            render.append(hook.render_s)
            frames = hook.frames
    p, f, r = statistics.median(plain), statistics.median(filmed), statistics.median(render)
    out = {
        "simulated_s": a.seconds,
        "frames": frames,
        "size": [w, h],
        "fps": a.fps,
        "gl_backend": BACKEND,
        "wall_s_without_video_median": round(p, 3),
        "wall_s_with_video_median": round(f, 3),
        "render_s_median": round(r, 3),
        "render_ms_per_frame": round(1000 * r / max(frames, 1), 1),
        "overhead_beyond_rendering_ratio": round((f - r) / p, 3),
        "repeat": a.repeat,
        "note": "shared 2-core machine (other sessions running); software OpenGL (no GPU)",
        "command": "python benchmarks/bench_video.py",
    }
    print(json.dumps(out, indent=2))
    if not a.no_save:
        merge("video", out)


if __name__ == "__main__":
    main()

"""`salamander results`: regenerate docs/results.md and docs/figures/ (run by hand, not in CI).

SAC-IC, SAC, PI and pure pursuit on the straight path from 3 start offsets (paper Fig. 5), the
sine (Fig. 6), circle and figure-8, over several mocap-noise seeds; the fair comparison (Pareto
figures, speed-matched classical controllers, sway floors, the straight-path bars); every seed
policy on the named and validation paths (also written to the seed table file); and the
controllers under perturbed robot and mocap. The report is `offboard/results.py`; this command
parses the flags and shows the progress.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander results`."""
    from offboard.results import ReportOptions

    d = ReportOptions()
    parser.add_argument(
        "--seeds", type=int, default=d.seeds, help=f"mocap-noise seeds per run (default {d.seeds})"
    )
    parser.add_argument(
        "--mocap-noise",
        type=float,
        default=d.mocap_noise,
        help=f"mocap position noise std of the seeded runs, m (default {d.mocap_noise:g})",
    )
    parser.add_argument("--out", default=str(d.out), help="markdown file")
    parser.add_argument("--figures", default=str(d.figures), help="plot directory")
    parser.add_argument("--config", default=None, help="planner config YAML (default: shipped)")
    parser.add_argument(
        "--jobs",
        type=int,
        default=d.jobs,
        help=f"episodes run in parallel processes (default {d.jobs})",
    )
    parser.add_argument(
        "--seed-policies",
        default=str(d.seed_policies),
        help="folder of seed policies <algorithm>-s<seed>.onnx (algorithm sac-ic or sac) for the "
        "seed table; a missing or empty folder gives a section that says so "
        f"(default {d.seed_policies})",
    )
    parser.add_argument(
        "--seeds-table",
        default=str(d.seeds_table),
        help=f"markdown file the seed table is also written to (default {d.seeds_table})",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="one seed; no robustness, seed table or speed matching (a check that it runs)",
    )


def run(args: argparse.Namespace) -> int:
    """Run every episode, write the markdown and the plots (offboard/results.py)."""
    from offboard.results import ReportOptions, write_report
    from salamander.progress import Progress, bar_text, clock_text, eta_text

    opts = ReportOptions(
        seeds=args.seeds,
        mocap_noise=args.mocap_noise,
        out=Path(args.out),
        figures=Path(args.figures),
        config=args.config,
        jobs=args.jobs,
        quick=args.quick,
        seed_policies=Path(args.seed_policies),
        seeds_table=Path(args.seeds_table),
    )
    shown = Progress()
    t0 = time.perf_counter()

    def on_done(n: int, total: int, key: tuple) -> None:
        elapsed = time.perf_counter() - t0
        shown.update(
            f"{bar_text(n / total)} {n}/{total} episodes  {clock_text(elapsed)}"
            f"  ETA {eta_text(n, total, elapsed)}  last: {' '.join(map(str, key))}",
            force=n == total,
        )

    try:
        wall = write_report(opts, on_done)
    finally:
        shown.close()
    extra = "" if opts.quick else f", {opts.seeds_table}"
    print(f"wrote {opts.out}{extra} and {opts.figures}/ in {wall:.0f} s")
    return 0

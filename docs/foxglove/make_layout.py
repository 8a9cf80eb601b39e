"""Writes docs/foxglove/salamander.json, the Foxglove layout for the services' channels, with the
foxglove-sdk's layout builders (so the file follows the SDK's layout format).

    python docs/foxglove/make_layout.py

Panels: 3D (world frame: robot frames from /tf, target path and trajectory scene entities, mocap
pose), cross-track error plot (/observation.cross_track_m), onboard mode over time (/state.mode),
and the log of modes, stops, e-stops and faults (/log).
"""

from __future__ import annotations

import json
from pathlib import Path

import foxglove.layouts as fl

OUT = Path(__file__).with_name("salamander.json")


def layout() -> fl.Layout:
    """The layout."""
    three_d = fl.ThreeDeePanel(
        title="robot, path and trajectory (world)",
        config=fl.ThreeDeeConfig(
            follow_tf="trunk", fixed_frame="world", follow_mode="follow-position"
        ),
    )
    cross_track = fl.PlotPanel(
        title="cross-track error (m)",
        config=fl.PlotConfig(
            paths=[fl.PlotSeries(value="/observation.cross_track_m", label="cross-track (m)")]
        ),
    )
    modes = fl.StateTransitionsPanel(
        title="onboard mode",
        config=fl.StateTransitionsConfig(
            paths=[fl.StateTransitionsSeries(value="/state.mode", label="mode")]
        ),
    )
    log = fl.LogPanel(title="modes, stops, faults", config=fl.LogConfig(topic_to_render="/log"))
    right = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(content=cross_track),
            fl.SplitItem(content=modes),
            fl.SplitItem(content=log),
        ],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[fl.SplitItem(proportion=2, content=three_d), fl.SplitItem(content=right)],
        )
    )


if __name__ == "__main__":
    text = layout().to_json()
    OUT.write_text(json.dumps(json.loads(text), indent=2) + "\n")
    print(f"wrote {OUT}")

"""The views of a run as it goes, beside its trace: ``run.mcap`` and the live Foxglove view
(``docs/foxglove.md``). Both need the ``viz`` extra."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mdcpp_sim.errors import InputError
from mdcpp_sim.runner.deployment import Say
from mdcpp_sim.scenario import Scenario


@dataclass(frozen=True)
class Live:
    """``--live``: serve the run over the Foxglove WebSocket protocol, paced to ``speed``
    simulated seconds per wall second; with ``wait`` (seconds), the clock starts once a client
    has subscribed, or after ``wait`` seconds without one (with a warning)."""

    speed: float = 10.0
    host: str = "127.0.0.1"
    port: int = 8765
    wait: float | None = None

    def __post_init__(self) -> None:
        if not (self.speed > 0 and self.speed != float("inf")):
            raise InputError(f"--speed {self.speed}: give a positive number")
        if self.wait is not None and not (0 < self.wait < float("inf")):
            raise InputError(f"--live-wait {self.wait}: give a positive number of seconds")


def require_views(mcap: bool, live: Live | None) -> None:
    """``--mcap`` and ``--live`` need the viz extra: an input error naming it, before anything
    is written."""
    if mcap or live is not None:
        from mdcpp_sim.output.viz import require_sdk

        require_sdk("--mcap" if mcap else "--live")


def open_views(sc: Scenario, targets: frozenset, out: Path | None, mcap: bool,
               live: Live | None, say: Say) -> list:
    """The run's views that were asked for, opened: ``run.mcap`` in ``out`` and the live view.
    If one cannot open, those already open are closed before the error propagates."""
    if not (mcap or live is not None):
        return []
    from mdcpp_sim.output.viz import LAYOUT, McapRecorder, RunSetup

    setup = RunSetup.from_config(sc.meaning(), targets)
    views: list = []
    try:
        if mcap:
            assert out is not None  # checked before anything was written (runs.run)
            views.append(McapRecorder(out / "run.mcap", setup))
        if live is not None:
            from mdcpp_sim.output.live import LiveView

            view = LiveView(setup, live.speed, live.host, live.port, live.wait, say)
            views.append(view)
            wait = (f"; the clock starts when a client subscribes (or in {live.wait:g} s)"
                    if live.wait is not None else "")
            if live.host in ("0.0.0.0", "::"):
                wait += f"; from another machine, use this machine's address for {live.host}"
            say(f"live view on {view.url} at {live.speed:g} x real time (in Foxglove: Open "
                f"connection, Foxglove WebSocket, {view.url}; layout: {LAYOUT}){wait}")
    except BaseException:
        for view in views:
            view.close(keep=False)
        raise
    return views

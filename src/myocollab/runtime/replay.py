"""Replay a recorded session through the same loop, as fast as possible, and compare.

The logged raw chunks of every stream are handed back cycle by cycle (including the input
faults: a lost publisher raises again, a changed channel count is delivered again), the
robot returns the logged states, and the loop's safety inputs that depend on wall time (the
streak of missed deadlines, the operator's button) are taken from the log. What the loop
computes from them — force, Delta F, sub-motion, request, command, safety flags — must then
equal the log; :func:`replay_session` reports the largest difference.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from myocollab.interfaces import RobotState
from myocollab.runtime.clock import FakeClock
from myocollab.runtime.config import config_from_dict
from myocollab.runtime.factory import Pipeline, build_pipeline
from myocollab.runtime.loop import EVENT_CHANNELS, EVENT_LOST, CycleRecord, OnlineLoop
from myocollab.runtime.recorder import SessionLog, StreamLog, read_session
from myocollab.runtime.safety import SafetyLayer
from myocollab.runtime.sources import Chunk, StreamLostError

#: Outputs compared between the log and the replay.
COMPARED: tuple[str, ...] = ("force_n", "dforce_n", "v_request_m_s", "v_command_m_s", "submotion", "flags")


class LoggedSource:
    """Hands back, at pull ``k``, the rows a stream delivered in logged cycle ``k``."""

    def __init__(self, key: str, log: StreamLog, cycles: dict[str, np.ndarray]) -> None:
        self.name = log.name
        self.n_channels = log.n_channels
        self._log = log
        self._events = cycles.get(f"input_event_{key}", np.zeros(0, dtype=np.int64))
        self._bad = cycles.get(f"bad_width_{key}", np.zeros(0, dtype=np.int64))
        self._bounds = np.searchsorted(log.cycle, np.arange(len(self._events) + 1), side="left")
        self._k = 0

    def pull(self) -> Chunk:
        k = self._k
        self._k += 1
        if k >= len(self._events):
            return Chunk.empty(self.n_channels)
        if self._events[k] == EVENT_LOST:
            raise StreamLostError(f"(replayed) stream '{self.name}' lost")
        if self._events[k] == EVENT_CHANNELS:
            return Chunk(np.empty((0, int(self._bad[k]))), np.empty(0))
        a, b = self._bounds[k], self._bounds[k + 1]
        return Chunk(self._log.samples[a:b], self._log.timestamps[a:b])

    def close(self) -> None:
        pass


class LoggedRobot:
    """Returns the logged robot states in order and remembers the commands it is given."""

    def __init__(self, cycles: dict[str, np.ndarray]) -> None:
        self._t = cycles["robot_t_s"]
        self._p = cycles["robot_position_m"]
        self._c = cycles["robot_contact_n"]
        self._k = 0
        self.commands: list[np.ndarray] = []
        self.n_stops = 0

    def read_state(self) -> RobotState:
        k = min(self._k, len(self._t) - 1)
        self._k += 1
        return RobotState(float(self._t[k]), self._p[k].copy(), np.zeros(3), self._c[k].copy())

    def send_velocity(self, velocity_m_s: np.ndarray) -> None:
        self.commands.append(np.asarray(velocity_m_s, dtype=np.float64).copy())

    def stop(self) -> None:
        self.n_stops += 1
        self.commands.append(np.zeros(3))


@dataclass
class ReplayResult:
    """Outcome of :func:`replay_session`.

    Attributes
    ----------
    n_cycles : int
    max_abs_diff : dict of str -> float
        Largest |logged - replayed| per compared output (NaN-aware: NaN in both counts as equal).
    records : list of CycleRecord
        The replayed cycles.
    wall_s : float
        Time the replay took, s.
    """

    n_cycles: int
    max_abs_diff: dict[str, float]
    records: list[CycleRecord] = field(repr=False)
    wall_s: float = 0.0

    def ok(self, atol: float = 1e-6) -> bool:
        """Every compared output within ``atol``."""
        return all(v <= atol for v in self.max_abs_diff.values())


def _diff(a: np.ndarray, b: np.ndarray) -> float:
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        return float("inf")
    if a.size == 0:
        return 0.0
    both_nan = np.isnan(a) & np.isnan(b)
    d = np.abs(np.where(both_nan, 0.0, a - b))
    d[np.isnan(d)] = np.inf
    return float(d.max())


def replay_log(session: SessionLog, pipeline: Pipeline) -> ReplayResult:
    """Run ``session`` through a fresh loop built around ``pipeline`` and compare the outputs."""
    import time

    cfg = config_from_dict(session.config, where=f"{session.path}:config_json")
    cycles = session.cycles
    n = session.n_cycles
    clock = FakeClock(float(cycles["t_sched_s"][0]) if n else 0.0)
    sources = {key: LoggedSource(key, s, cycles) for key, s in session.streams.items()}
    robot = LoggedRobot(cycles)
    loop = OnlineLoop(
        emg=sources["emg"],
        angles=sources.get("angles"),
        force_stream=sources.get("force"),
        force_source=pipeline.force_source,
        controller=pipeline.controller,
        robot=robot,
        clock=clock,
        cycle_s=session.cycle_s,
        classifier=pipeline.classifier,
        safety=SafetyLayer(cfg.safety),
    )
    records: list[CycleRecord] = []
    t0 = time.perf_counter()
    for k in range(n):
        clock.sleep_until(float(cycles["t_sched_s"][k]))
        res = loop.step(
            float(cycles["t_sched_s"][k]),
            late_streak=int(cycles["late_streak"][k]),
            operator_stop=bool(cycles["operator_stop"][k]),
        )
        records.append(res.record)
    wall = time.perf_counter() - t0
    diffs: dict[str, float] = {}
    for name in COMPARED:
        replayed = np.array([getattr(r, name) for r in records]) if records else np.zeros((0,))
        logged = cycles[name][:n]
        diffs[name] = _diff(logged.reshape(replayed.shape) if logged.size == replayed.size else logged, replayed)
    return ReplayResult(n, diffs, records, wall)


def replay_session(
    path: str, model_path: str | None = None, controller_path: str | None = None
) -> ReplayResult:
    """Read ``path`` and replay it through the pipeline its configuration names.

    Parameters
    ----------
    path : str
        Session file written by :class:`~myocollab.runtime.recorder.SessionRecorder`.
    model_path, controller_path : str, optional
        Override the force model / actor-critic folder recorded in the configuration
        (``model_path`` as ``force.model_path``: ``"A,B,C"`` is a seed ensemble).
    """
    session = read_session(path)
    cfg = config_from_dict(session.config, where=f"{path}:config_json")
    return replay_log(session, build_pipeline(cfg, model_path, controller_path))

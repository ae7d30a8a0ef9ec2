"""Per-participant calibration for the estimated-force path, and task-trial recordings.

* :func:`record_task_trials` — the participant's EMG, joint angles and force-sensor reading
  during assembly trials (true-force path, the reference follower as controller,
  ``CollabAssemblyEnv(record_signals=True)``): the data on which a force model must work.
* :func:`calibrate_participant` — simulate the calibration session (workstation protocol by
  default), check its posture coverage of the task, fit a force model, save it; warns when the
  task would leave the calibrated range; with ``rehearsal_trials`` also records
  :func:`record_rehearsal` and trains on both.
* :func:`calibration_record` — a run's non-default calibration options for its results.

No algorithm logic lives here: the protocol is :mod:`myocollab.sim.participant.protocol`, the
coverage :mod:`myocollab.data.coverage`, the models :mod:`myocollab.force`.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.data.recording import Recording
from myocollab.interfaces import OBS_LAYOUT

#: Episode seeds of recorded task trials (disjoint from the controller comparison's 1_000_000 + i).
TASK_TRIAL_SEED_BASE = 2_000_000
#: Episode seeds of rehearsal trials recorded for calibration (``rehearsal_trials``): disjoint from the
#: comparison's evaluation trials (1_000_000 + i) and the offline task-trial test set (2_000_000 + i).
REHEARSAL_SEED_BASE = 3_000_000
#: Session whose electrodes stay on from calibration to the task (the environment's default).
CALIBRATION_SESSION = 1
#: Default calibration length, s.
CALIBRATION_S = 600.0
#: Warn when more than this fraction of the task's postures lies outside the calibrated range.
MAX_OUTSIDE = 0.2
#: Probability of an insertion push per hold push at the hole / insertion height in the
#: ``workstation-insertion`` protocol (chosen on participants 4-6, not on the test participants 1-3:
#: ``benchmarks/issue12/select_protocol.py``, docs/results/force_estimated_path.md).
INSERTION_PUSH_P = 0.5
#: Calibration protocols: the simulator's two, and the workstation with insertion pushes (a deviation).
CALIBRATION_PROTOCOLS = ("workstation", "workstation-insertion", "free_guiding")


def calibration_workstation(person: Any, protocol: str) -> Any:
    """The :class:`~myocollab.sim.participant.protocol.Workstation` of ``protocol`` for ``person``
    (``None`` for free guiding). ``workstation-insertion``: the default workstation with
    ``insertion_push_p = INSERTION_PUSH_P``. Unknown protocols raise ``ValueError`` naming them."""
    from dataclasses import replace

    if protocol not in CALIBRATION_PROTOCOLS:
        raise ValueError(f"calibration protocol must be one of {CALIBRATION_PROTOCOLS}, got {protocol!r}")
    if protocol == "free_guiding":
        return None
    ws = person.workstation()
    return replace(ws, insertion_push_p=INSERTION_PUSH_P) if protocol == "workstation-insertion" else ws


def record_task_trials(
    participant_seed: int,
    n_trials: int,
    *,
    arm: str = "light",
    seed_base: int = TASK_TRIAL_SEED_BASE,
    session: int = CALIBRATION_SESSION,
) -> list[Recording]:
    """``n_trials`` assembly trials of the reference follower, each as a 1 kHz Recording.

    The controller sees the true force plus sensor noise, so the trials do not depend on any
    force model; the recordings hold what the participant's sensors measured meanwhile (warm-up
    included, ``meta["warmup_s"]``). Trial ``i`` uses ``env.reset(seed=seed_base + i)``.
    """
    from myocollab.sim.assembly.env import CollabAssemblyEnv, NullReward
    from myocollab.sim.assembly.follower import HumanFollower

    env = CollabAssemblyEnv(participant_seed=participant_seed, participant_session=session,
                            participant_arm=arm, record_signals=True, reward=NullReward())
    ctl = HumanFollower()
    out = []
    for i in range(int(n_trials)):
        obs, _ = env.reset(seed=seed_base + i)
        ctl.reset()
        done = False
        while not done:  # bounded by the environment's time limit
            obs, _, term, trunc, _ = env.step(ctl.act(*OBS_LAYOUT.split(obs)))
            done = bool(term or trunc)
        out.append(env.trial_recording())
    env.close()
    return out


def concat_recordings(recs: list[Recording], label: str) -> Recording:
    """Trials back to back as one Recording (times made continuous; meta keeps the trial lengths)."""
    if not recs:
        raise ValueError("concat_recordings: no recordings")
    fs = recs[0].fs_hz
    emg = np.concatenate([r.emg for r in recs])
    angles = None if recs[0].angles is None else np.concatenate([r.angles for r in recs if r.angles is not None])
    force = None if recs[0].force is None else np.concatenate([r.force for r in recs if r.force is not None])
    r0 = recs[0]
    return Recording(t=np.arange(emg.shape[0]) / fs, emg=emg, fs_hz=fs, angles=angles, force=force,
                     emg_names=r0.emg_names, angle_names=r0.angle_names, force_names=r0.force_names,
                     meta={"participant": r0.meta.get("participant", ""), "session": label, "source": label,
                           "trial_samples": [r.n_samples for r in recs]})


def record_rehearsal(
    participant_seed: int, n_trials: int, *, arm: str = "light", session: int = CALIBRATION_SESSION
) -> tuple[Recording, list[Recording]]:
    """The rehearsal of a calibration (a deviation, ``calibrate_participant(rehearsal_trials=N)``).

    ``n_trials`` (>= 1) reference-follower trials on the true-force path on episode seeds
    :data:`REHEARSAL_SEED_BASE` + i (:func:`record_task_trials`), in ``session`` (the
    calibration's: electrodes unchanged). Returns the trials back to back as one 1 kHz Recording
    labelled ``rehearsal`` (:func:`concat_recordings`; the file ``rehearsal.npz``) and the trials
    themselves (``meta["trial"]["success"]`` per trial).
    """
    if isinstance(n_trials, bool) or not isinstance(n_trials, int) or n_trials < 1:
        raise ValueError(f"record_rehearsal: n_trials must be an integer >= 1, got {n_trials!r}")
    trials = record_task_trials(participant_seed, n_trials, arm=arm, seed_base=REHEARSAL_SEED_BASE, session=session)
    return concat_recordings(trials, "rehearsal"), trials


def calibration_record(
    *, seconds: float = CALIBRATION_S, protocol: str = "workstation", seeds: int = 1, rehearsal_trials: int = 0,
    force_models: Mapping[int, Sequence[str | Path]] | None = None,
) -> dict[str, Any]:
    """The calibration options of a run that differ from their defaults, for its results' ``protocol``.

    ``seconds``: session length, s; ``protocol``: one of :data:`CALIBRATION_PROTOCOLS`; ``seeds``:
    ensemble members trained on each calibration (``assembly compare --calibration-seeds``);
    ``rehearsal_trials``: ``calibrate_participant(rehearsal_trials=N)`` (then also
    ``rehearsal_seed_base``); ``force_models``: saved models used instead of a calibration
    (``assembly compare --force-model``), participant seed -> its model folders (several: a seed
    ensemble), stored as ``{"<seed>": ["folder", ...]}`` with the paths as given. Empty for the
    defaults, so that default results keep their exact JSON.
    """
    rec: dict[str, Any] = {}
    if float(seconds) != CALIBRATION_S:
        rec["seconds"] = float(seconds)
    if protocol != "workstation":
        rec["protocol"] = protocol
    if seeds != 1:
        rec["seeds"] = int(seeds)
    if rehearsal_trials:
        rec["rehearsal_trials"] = int(rehearsal_trials)
        rec["rehearsal_seed_base"] = REHEARSAL_SEED_BASE
    if force_models:
        rec["force_models"] = {str(int(p)): [str(m) for m in ms] for p, ms in force_models.items()}
    return rec


@dataclass
class Calibration:
    """Result of :func:`calibrate_participant`."""

    participant_seed: int
    arm: str
    model_dir: Path
    protocol: str
    seconds: float
    coverage: dict[str, Any]
    warning: str | None
    #: Wall time of the simulation (session, then rehearsal trials), s; file writes excluded.
    simulate_s: float
    #: Wall time of the model's fit, s.
    train_s: float
    fit_info: dict[str, Any] = field(default_factory=dict)
    #: Rehearsal trials recorded and trained on beside the session (0: none, the issue-12 protocol).
    rehearsal_trials: int = 0
    #: Their length, s (warm-ups included).
    rehearsal_s: float = 0.0
    #: The recordings the model was trained on, in order (``calibration.npz``, then ``rehearsal.npz``).
    data_files: list[Path] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"participant_seed": self.participant_seed, "arm": self.arm, "model_dir": str(self.model_dir),
                "protocol": self.protocol, "seconds": self.seconds, "coverage": self.coverage,
                "warning": self.warning, "simulate_s": self.simulate_s, "train_s": self.train_s,
                "fit_info": self.fit_info, "rehearsal_trials": self.rehearsal_trials,
                "rehearsal_s": self.rehearsal_s, "data_files": [str(p) for p in self.data_files]}


def calibrate_participant(
    participant_seed: int,
    out_dir: str | Path,
    *,
    arm: str = "light",
    seconds: float = CALIBRATION_S,
    protocol: str = "workstation",
    model: str = "aga-tgnn",
    seed: int = 0,
    hyperparameters: dict[str, Any] | None = None,
    session: int = CALIBRATION_SESSION,
    max_outside: float = MAX_OUTSIDE,
    rehearsal_trials: int = 0,
) -> Calibration:
    """Simulate the calibration session, check its coverage of the task, fit and save ``model``.

    ``protocol``: one of :data:`CALIBRATION_PROTOCOLS` (``workstation``: the issue-12 protocol;
    ``workstation-insertion``: plus insertion pushes at the hole, see :func:`calibration_workstation`).

    ``rehearsal_trials`` (a deviation, default 0): after the session, the participant also does
    this many assembly trials with the reference follower on the true-force path
    (:func:`record_rehearsal`: the force sensor a calibration needs is still on; same session,
    electrodes unchanged; episode seeds :data:`REHEARSAL_SEED_BASE` + i, disjoint from the
    evaluation trials and the offline task-trial test set), written back to back to
    ``out_dir/rehearsal.npz``; the model is trained
    on the session and the rehearsal (each split chronologically into training and validation),
    and the coverage is that of both.

    The model goes to ``out_dir/model``, the session to ``out_dir/calibration.npz``, the coverage
    (against the task's postures by inverse kinematics over the task box) to the result. A
    calibration that leaves more than ``max_outside`` of the task's postures outside the
    calibrated range raises a :class:`UserWarning` naming the numbers (and still returns).
    """
    if isinstance(rehearsal_trials, bool) or not isinstance(rehearsal_trials, int) or rehearsal_trials < 0:
        raise ValueError(f"rehearsal_trials must be an integer >= 0, got {rehearsal_trials!r}")
    from myocollab.data.coverage import posture_coverage
    from myocollab.data.io import write_recording
    from myocollab.force import make_estimator
    from myocollab.force.base import spec_rig
    from myocollab.sim.participant import Participant

    person = Participant(participant_seed, arm=arm)
    ws = calibration_workstation(person, protocol)  # checks the protocol before anything is written
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rec = person.simulate_session(seconds, session, protocol="free_guiding" if ws is None else "workstation",
                                  workstation=ws)
    data = [rec]
    if rehearsal_trials:
        data.append(record_rehearsal(participant_seed, rehearsal_trials, arm=arm, session=session)[0])
    sim_s = time.perf_counter() - t0
    files = [out / "calibration.npz", out / "rehearsal.npz"][: len(data)]
    for r, f in zip(data, files, strict=True):
        write_recording(r, f)
    task, names = person.task_postures()
    assert all(r.angles is not None for r in data)
    rep = posture_coverage(np.concatenate([r.angles for r in data if r.angles is not None]), task, names)
    msg = rep.warning(max_outside)
    if msg:
        warnings.warn(f"participant {participant_seed}: {msg}", UserWarning, stacklevel=2)
    est = make_estimator(model, seed=seed, **(hyperparameters or {}))
    t1 = time.perf_counter()
    est.fit(data)
    train_s = time.perf_counter() - t1
    path = est.save(out / "model", rig=spec_rig(est, rec.rig))  # the calibration session's participant
    info = {k: v for k, v in est.fit_info_.items() if k != "history"}
    return Calibration(participant_seed, arm, path, protocol, float(seconds), rep.to_dict(), msg, sim_s, train_s, info,
                       rehearsal_trials, float(data[1].duration_s) if rehearsal_trials else 0.0, files)

"""A standard reference movement at the start of a session, and recordings that begin with it.

EMG labs re-reference amplitudes at the start of every session on a standard contraction
instead of retraining. The simulator's calibration protocols are random (no two sessions
start with the same activity), so this script records one: the person holds the handle at the
workstation's start pose (the robot holds still) and, from rest, pushes ``REF_FORCE_N`` along
+x, -x, +y, -y, +z, -z in turn (0.5 s min-jerk ramp, 2 s hold, 0.5 s release, 0.5 s rest),
``REF_SECONDS`` = 24 s in all. It uses the session's own stream (same participant and session
seed, so the same electrodes and sensor biases as the session; its own trial noise), through
the simulator's public API; nothing in ``sim`` is changed.

Usage: ``.venv/bin/python benchmarks/issue12/reference_block.py SRC.npz PARTICIPANT SESSION OUT.npz [ARM]``
writes ``OUT.npz`` = [24 s reference block][SRC.npz], one continuous time axis (SRC must be
session SESSION of PARTICIPANT). Then ``--rereference-s 24`` re-references on the block.
"""

from __future__ import annotations

import sys

import numpy as np

from myocollab.data.io import read_recording, write_recording
from myocollab.data.recording import Recording
from myocollab.sim.participant import Participant

REF_FORCE_N: float = 8.0
REST_S, RAMP_S, HOLD_S, GAP_S = 3.0, 0.5, 2.0, 0.5
DIRECTIONS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64)
REF_SECONDS: float = REST_S + len(DIRECTIONS) * (2 * RAMP_S + HOLD_S + GAP_S)
#: The block's trial index in the session stream (the session itself is trial 0).
REF_TRIAL: int = 1000


def _min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def intended_force(t: float) -> np.ndarray:
    """The block's intended hand force at time ``t`` (s from its start), N, shape (3,)."""
    if t < REST_S:
        return np.zeros(3)
    per = 2 * RAMP_S + HOLD_S + GAP_S
    i = min(int((t - REST_S) // per), len(DIRECTIONS) - 1)
    u = t - REST_S - i * per
    if u < RAMP_S:
        w = _min_jerk(u / RAMP_S)
    elif u < RAMP_S + HOLD_S:
        w = 1.0
    elif u < 2 * RAMP_S + HOLD_S:
        w = 1.0 - _min_jerk((u - RAMP_S - HOLD_S) / RAMP_S)
    else:
        w = 0.0
    return REF_FORCE_N * w * DIRECTIONS[i]


def record_block(participant: Participant, session: int, fs_hz: float) -> Recording:
    """The reference block of ``session`` (EMG, angles, measured force), isometric at the start pose."""
    stream = participant.stream(session, fs_hz)
    pos = np.asarray(participant.workstation().start_m, dtype=np.float64)
    stream.reset(pos, trial=REF_TRIAL)
    chunk = participant.config.samples_per_solve(fs_hz)
    n_total = int(round(REF_SECONDS * fs_hz))
    emg, ang, frc = np.empty((n_total, 6)), np.empty((n_total, 4)), np.empty((n_total, 3))
    k = 0
    while k < n_total:
        n = min(chunk, n_total - k)
        out = stream.step(pos, intended_force(k / fs_hz), n)
        emg[k:k + n], ang[k:k + n], frc[k:k + n] = out.emg, out.angles_deg, out.force_measured_n
        k += n
    return Recording(t=np.arange(n_total) / fs_hz, emg=emg, fs_hz=fs_hz, angles=ang, force=frc)


def with_block(src: Recording, block: Recording) -> Recording:
    """[block][src] on one time axis, with src's names and metadata (plus the block's length)."""
    n0 = block.n_samples
    t = np.arange(n0 + src.n_samples) / src.fs_hz + float(src.t[0])
    assert src.angles is not None and src.force is not None and block.angles is not None and block.force is not None
    meta = {**src.meta, "reference_block_s": REF_SECONDS, "reference_block_force_n": REF_FORCE_N}
    return Recording(t=t, emg=np.vstack([block.emg, src.emg]), fs_hz=src.fs_hz,
                     angles=np.vstack([block.angles, src.angles]), force=np.vstack([block.force, src.force]),
                     emg_names=src.emg_names, angle_names=src.angle_names, force_names=src.force_names, meta=meta)


def main() -> None:
    src_path, pseed, session, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    arm = sys.argv[5] if len(sys.argv) > 5 else "light"
    src = read_recording(src_path)
    seeds = src.meta.get("seeds", {})
    if seeds and (int(seeds.get("participant", pseed)) != pseed or int(seeds.get("session", session)) != session):
        raise SystemExit(f"{src_path} is participant {seeds.get('participant')} session {seeds.get('session')}, "
                         f"not {pseed} / {session}")
    block = record_block(Participant(pseed, arm=arm), session, src.fs_hz)
    write_recording(with_block(src, block), out)
    print(f"wrote {out}: {REF_SECONDS:g} s reference block + {src.duration_s:.1f} s of {src_path}")


if __name__ == "__main__":
    main()

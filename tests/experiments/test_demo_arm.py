"""``myocollab demo --arm myoarm`` runs the environment on the myoArm (issue 13): the arm reaches the
recordings, the force models and every controller cell, and the controllers' env streams the
myoArm participant's EMG (not the light arm's)."""

from __future__ import annotations

import numpy as np

from myocollab.experiments.demo import DemoConfig, build_cells


class _Zero:
    """A ForceSource that estimates nothing (the EMG must still be simulated)."""

    def __init__(self) -> None:
        self.samples = 0

    def reset(self) -> None:
        self.samples = 0

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        self.samples += emg.shape[0]
        return np.zeros(3)


def test_demo_cells_carry_the_arm_to_every_participant_stage() -> None:
    cells = build_cells(DemoConfig.quick_config(arm="myoarm"))
    people = [c for c in cells if "participant" in c.config]
    kinds = {c.kind for c in people}
    assert {"recordings", "force", "controller"} <= kinds
    assert {c.config["participant"]["arm"] for c in people} == {"myoarm"}
    light = build_cells(DemoConfig.quick_config(arm="light"))
    assert {c.config["participant"]["arm"] for c in light if "participant" in c.config} == {"light"}


def test_controllers_env_runs_on_the_myoarm() -> None:
    from myocollab.experiments.assembly_compare import prepare_participant

    sources: list[_Zero] = []

    def factory() -> _Zero:
        sources.append(_Zero())
        return sources[-1]

    setup = prepare_participant(1, force_source_factory=factory, arm="myoarm", n_demos=1)
    env = setup.env_factory("assembly")
    assert env.rig.participant.arm == "myoarm" and env.force_path == "estimated"
    assert type(env._participant.arm).__name__ == "MyoArm"
    env.reset(seed=0)
    for _ in range(2):
        env.step(np.zeros(3))
    assert sources[-1].samples > 0  # the myoArm participant's EMG reached the force source
    assert env.criteria is setup.criteria  # the reward's criteria are the ones the report scores with

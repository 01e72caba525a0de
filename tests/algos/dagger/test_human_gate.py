"""HG-DAgger with a person on fork: a scripted screen holds Space and steers; the take-over is the correction."""

import json

import numpy as np
import pytest

from ilkit.algos.bc import TrainConfig
from ilkit.algos.dagger.config import DaggerConfig, GateConfig
from ilkit.algos.dagger.loop import DaggerRun
from ilkit.algos.dagger.report import round_line
from ilkit.collect.devices import InputState
from ilkit.config import from_dict
from ilkit.data import Dataset
from ilkit.envs.registry import ENVS, EnvSpec
from ilkit.errors import IlkitError
from ilkit.policies.config import PolicySpec

FORK_GAIN = 0.6  # fork's keyboard gain: Left held steers -0.6
TAKE = range(20, 30)
SMALL = dict(env="fork", demos=3, per_round=1, rollout_steps=60, eval_episodes=2, num_envs=1,
             train=TrainConfig(steps=50, batch_size=32, progress=False), policy=PolicySpec(hidden=64, depth=2))


class FakeScreen:
    """Returns a scripted list of input states (one per rollout step), then idle ones."""

    def __init__(self, states: list[InputState]) -> None:
        self.states, self.polls = list(states), 0

    def poll(self) -> InputState:
        s = self.states[self.polls] if self.polls < len(self.states) else InputState()
        self.polls += 1
        return s

    def show(self, frame: np.ndarray, lines: list[str]) -> None:
        pass


def holding_space(stop_at: int | None = None) -> list[InputState]:
    """Holds Space and steers left during steps 20-29; Escape at ``stop_at``."""
    states = [InputState() for _ in range(80)]
    for i in TAKE:
        states[i] = InputState(held=frozenset({"space", "Left"}), pressed=("space",) if i == TAKE[0] else ())
    if stop_at is not None:
        states[stop_at] = InputState(pressed=("Escape",))
    return states


def toggling_space() -> list[InputState]:
    """Presses Space at step 20 and again at 30 (taps: never seen held), steering left in between."""
    states = [InputState() for _ in range(80)]
    for i in TAKE:
        states[i] = InputState(held=frozenset({"Left"}), pressed=("space",) if i == TAKE[0] else ())
    states[30] = InputState(pressed=("space",))
    return states


@pytest.fixture(scope="module")
def round0(tmp_path_factory):
    """Demos and a round-0 policy, trained once; each human run starts from them (``data``, ``init_run``)."""
    root = tmp_path_factory.mktemp("round0")
    DaggerRun(DaggerConfig(rounds=0, **SMALL), root).run()
    return root


def human_config(round0, mode="hold", **kw) -> DaggerConfig:
    return DaggerConfig(rounds=1, data=str(round0 / "demos"), init_run=str(round0 / "round_000"), fps=1e4,
                        gate=GateConfig(kind="human", mode=mode), **{**SMALL, **kw})


def check_takeover(root):
    corr, roll = Dataset(root / "corrections"), Dataset(root / "rollouts")
    assert [(m.source, m.interface, m.length) for m in corr.episodes] == [("intervention", "keyboard", 10)]
    assert (corr.episodes[0].tags["intervention_start"], corr.episodes[0].tags["intervention_end"]) == (20, 30)
    np.testing.assert_allclose(corr.load_episode(0).action[:, 0], -FORK_GAIN)  # the person's keyboard actions
    rec = roll.load_episode(0)
    assert np.flatnonzero(rec.extra["pre_intervention"][:, 0]).tolist() == list(range(15, 20))  # gate.pre_steps = 5
    assert np.flatnonzero(rec.extra["expert_acted"][:, 0]).tolist() == list(TAKE)
    np.testing.assert_allclose(rec.action[20:30], corr.load_episode(0).action)  # what the person did was executed
    learner = np.ones(len(rec.action), bool)
    learner[20:30] = False
    np.testing.assert_allclose(rec.action[learner], rec.extra["action.learner"][learner])
    return rec


def test_a_held_take_over_is_saved_as_an_intervention_with_the_persons_actions(round0, tmp_path):
    run = DaggerRun(human_config(round0), tmp_path / "run", window=FakeScreen(holding_space()))
    rows = run.run()
    assert run.stopped is None and [r["round"] for r in rows] == [0, 1]
    rec = check_takeover(tmp_path / "run")
    row = rows[1]
    assert row["interventions"] == 1 and row["takeover_steps"] == [[20]] and row["correction_labels"] == 10
    assert row["rollout_steps"] == len(rec.action) and row["rollout_disagreement"] is None  # device reads are no labels
    assert row["disagreement"] is not None  # scored by fork's scripted expert, never by the person
    assert round_line(row).startswith("round 1: 1 take-over (step 20), labels ")
    assert (tmp_path / "run" / "takeovers.png").stat().st_size > 0
    saved = json.loads((tmp_path / "run" / "dagger.json").read_text())
    assert saved["device"] == "keyboard" and saved["gate"]["mode"] == "hold" and saved["num_envs"] == 1


def test_toggle_mode_gives_the_same_segment(round0, tmp_path):
    DaggerRun(human_config(round0, mode="toggle"), tmp_path / "run", window=FakeScreen(toggling_space())).run()
    check_takeover(tmp_path / "run")


def test_escape_stops_without_committing_the_rollout_and_a_resume_continues(round0, tmp_path):
    run = DaggerRun(human_config(round0), tmp_path / "run", window=FakeScreen(holding_space(stop_at=40)))
    rows = run.run()
    assert [r["round"] for r in rows] == [0] and "stop key Escape in round 1, rollout 1 of 1 at step 40" in run.stopped
    assert len(Dataset(tmp_path / "run" / "rollouts")) == 0 and len(Dataset(tmp_path / "run" / "corrections")) == 0
    assert len((tmp_path / "run" / "rounds.jsonl").read_text().splitlines()) == 1
    again = DaggerRun.resume(tmp_path / "run", window=FakeScreen(holding_space()))
    assert [r["round"] for r in again.run()] == [0, 1] and again.stopped is None
    check_takeover(tmp_path / "run")


def test_one_person_drives_one_env_and_old_configs_still_load(tmp_path):
    with pytest.raises(IlkitError, match="num_envs must be 1, got 2") as e:
        DaggerConfig(gate=GateConfig(kind="human"), num_envs=2)
    assert "\n" not in str(e.value)
    for bad, message in ((lambda: DaggerConfig(fps=5.0), "fps 5.0: paces a person's rollouts"),
                         (lambda: DaggerConfig(device="joystick"), "device 'joystick'"),
                         (lambda: GateConfig(mode="toggle"), "gate.mode toggle: only a person"),
                         (lambda: GateConfig(kind="human", label_pre_steps=2), "a person labels only the steps")):
        with pytest.raises(IlkitError, match=message):
            bad()
    old = {"env": "track", "rounds": 2, "gate": {"kind": "auto", "tau": 0.2}}  # a dagger.json from before device, fps, gate.mode
    cfg = from_dict(DaggerConfig, old)
    assert cfg.device == "keyboard" and cfg.fps is None and cfg.gate.mode == "hold"


def test_a_human_run_on_an_env_without_a_scripted_expert_asks_for_data(tmp_path, monkeypatch):
    pytest.importorskip("gym_pusht")
    # Every built-in env with a teleop mapping has a scripted expert: a pusht without one stands in.
    monkeypatch.setitem(ENVS, "pusht", EnvSpec("pusht", ENVS["pusht"].make))
    with pytest.raises(IlkitError, match="pusht: it has no scripted expert.*pass --data DIR"):
        DaggerRun(DaggerConfig(env="pusht", gate=GateConfig(kind="human"), num_envs=1), tmp_path / "run", window=FakeScreen([]))
    assert not (tmp_path / "run").exists()

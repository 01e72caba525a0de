import numpy as np
import pytest

from ilkit.envs import make_env, make_expert
from ilkit.envs.lunarlander import SOLVED_RETURN
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_expert
from tests.envs.contract import check_adapter


@pytest.mark.parametrize("name", ["lunarlander", "lunarlander-continuous"])
def test_adapter_contract(name):
    env = check_adapter(name)
    assert env.observation_space.shape == (8,)
    assert (env.action_space.shape == (2,)) == name.endswith("continuous")


@pytest.mark.parametrize("name, documented", [("lunarlander", 0.7), ("lunarlander-continuous", 0.9)])
def test_heuristic_expert_reaches_its_documented_success(name, documented):
    report, results = evaluate_expert(name, 10, seed=1000)
    assert report.success_rate >= documented
    for r in results:  # success is exactly "return >= 200", decided at the last step
        assert r.success == (r.total_return >= SOLVED_RETURN)
        assert r.terminated[-1] or r.truncated[-1]


def test_expert_reads_only_the_observation():
    env = make_env("lunarlander")
    expert = make_expert("lunarlander", env)
    obs, _ = env.reset(seed=3)
    assert expert.act(obs) == expert.act(obs.copy()) and isinstance(expert.act(obs), int)


def test_action_scores_argmax_is_the_heuristics_choice():
    """The scores copy Gymnasium's heuristic: their argmax must be its action at every state visited by
    the expert and by a random pilot (both legs' contact included), and the continuous expert has none."""
    env = make_env("lunarlander")
    expert = make_expert("lunarlander", env)
    rng = np.random.default_rng(0)
    checked, contact = 0, 0
    for ep in range(10):
        obs, _ = env.reset(seed=ep)
        for _ in range(400):
            scores, a = expert.action_scores(obs), expert.act(obs)
            assert scores.shape == (4,) and scores[a] == scores.max(), (obs, scores, a)
            checked, contact = checked + 1, contact + bool(obs[6] or obs[7])
            obs, _, term, trunc, _ = env.step(a if ep % 2 == 0 else int(rng.integers(4)))
            if term or trunc:
                break
    assert checked > 1000 and contact > 10, (checked, contact)
    cont = make_env("lunarlander-continuous")
    with pytest.raises(IlkitError, match="Box actions"):
        make_expert("lunarlander-continuous", cont).action_scores(cont.reset(seed=0)[0])

import pytest

from ilkit.envs import make_env, make_expert
from ilkit.envs.lunarlander import SOLVED_RETURN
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

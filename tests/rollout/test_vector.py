"""The parallel runner (one process per env) gives the same episodes as the in-process runner."""

import numpy as np
import pytest

from ilkit.envs import make_env
from ilkit.eval import evaluate_expert, evaluate_policy
from ilkit.rollout.runner import ExpertAgent, run_episodes
from ilkit.envs.registry import make_expert
from ilkit.data.normalizer import Normalizer
from ilkit.policies.config import PolicyConfig
from ilkit.policies.policy import build_policy


def assert_same(a, b):
    assert [r.seed for r in a] == [r.seed for r in b]
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.obs, y.obs)
        np.testing.assert_array_equal(x.actions, y.actions)
        np.testing.assert_array_equal(x.rewards, y.rewards)
        np.testing.assert_array_equal(x.terminated, y.terminated)
        np.testing.assert_array_equal(x.truncated, y.truncated)
        assert x.success == y.success and x.info.keys() == y.info.keys()


@pytest.mark.parametrize("name", ["fork", "lunarlander"])
def test_expert_vector_equals_serial(name):
    # fork's expert draws a side per episode from its agent seed: the parallel path must seed it the same way
    _, serial = evaluate_expert(name, 7, seed=40, num_envs=1)
    _, vector = evaluate_expert(name, 7, seed=40, num_envs=3, parallel=True)
    assert_same(serial, vector)
    if name == "fork":
        assert {r.info["passed_side"] for r in serial} == {"left", "right"}


def tiny_fork_policy(head: str):
    """An untrained, seeded chunk-2 policy of ``head`` for fork's observations."""
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    cfg = PolicyConfig(head=head, obs_shape=(6,), action_dim=1, hidden=16, depth=1, chunk=2)
    norm = Normalizer.fit({"observation.state": np.random.default_rng(0).normal(size=(50, 6)),
                           "action": np.random.default_rng(1).uniform(-1, 1, size=(50, 1))},
                          {"observation.state": "mean_std", "action": "min_max"})
    return build_policy(cfg, norm)


def test_policy_vector_equals_in_process_and_serial():
    policy = tiny_fork_policy("mse")
    _, serial = evaluate_policy(policy, "fork", 6, seed=3, num_envs=1)
    _, lockstep = evaluate_policy(policy, "fork", 6, seed=3, num_envs=3)
    _, vector = evaluate_policy(policy, "fork", 6, seed=3, num_envs=3, parallel=True)
    assert_same(lockstep, vector)  # same batches of queries: bitwise equal
    for x, y in zip(serial, vector):  # batch size 1 vs 3 may differ in the last float bits only
        np.testing.assert_allclose(x.actions, y.actions, atol=1e-5)
        assert x.length == y.length and x.success == y.success


def test_sampling_policy_vector_equals_in_process_at_the_same_width():
    # the README's claim: a head that samples shares one seeded generator across the batch, so the
    # parallel runner reproduces the in-process one at the same width (and only there)
    policy = tiny_fork_policy("mdn")
    _, lockstep = evaluate_policy(policy, "fork", 6, seed=3, num_envs=3)
    _, vector = evaluate_policy(policy, "fork", 6, seed=3, num_envs=3, parallel=True)
    assert_same(lockstep, vector)
    _, again = evaluate_policy(policy, "fork", 6, seed=3, num_envs=3)
    assert_same(lockstep, again)  # seeded: the draws repeat


def test_parallel_frames_max_steps_and_idle_slots():
    make = lambda: make_env("fork", render_mode="rgb_array")  # noqa: E731

    def agent(envs):
        return ExpertAgent([make_expert("fork", e) for e in envs], envs[0].action_space)

    seen = []
    kw = dict(render_episodes=2, max_steps=15, on_episode=seen.append)
    serial = run_episodes(make, agent, [1, 2, 3, 4, 5], num_envs=2, **kw)
    vector = run_episodes(make, agent, [1, 2, 3, 4, 5], num_envs=4, parallel=True, **kw)  # slots go idle at the end
    assert_same(serial, vector)
    assert all(r.length == 15 and r.truncated[-1] for r in vector)
    assert len(seen) == 10 and sorted(r.index for r in seen[5:]) == [0, 1, 2, 3, 4]
    for x, y in zip(serial, vector):
        assert len(x.frames) == len(y.frames) == (16 if x.index < 2 else 0)
        for f, g in zip(x.frames, y.frames):
            np.testing.assert_array_equal(f, g)


def test_cli_eval_num_envs_matches_serial_and_writes_video(tmp_path):
    import json

    from typer.testing import CliRunner

    from ilkit.cli import app

    def run(*extra):
        result = CliRunner().invoke(app, ["eval", "--expert", "scripted", "--env", "fork", "--episodes", "5", "--seed", "9",
                                          "--json", *extra])
        assert result.exit_code == 0, result.output
        return json.loads(result.stdout.strip().splitlines()[-1])

    serial = run()
    vector = run("--num-envs", "2", "--video", str(tmp_path / "v.gif"), "--video-episodes", "1")
    for key in ("success_rate", "mean_return", "mean_length", "left_fraction"):
        assert serial[key] == vector[key]
    assert (tmp_path / "v.gif").stat().st_size > 0

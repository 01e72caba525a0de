"""The inference-delay model and its executors: wait, skip, async (LeRobot's 0.3 / 0.7) and rtc (inpainting)."""

import json
import sys

import numpy as np
import pytest
import torch

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_policy
from ilkit.eval.evaluate import EvalConfig
from ilkit.execute import Async, Controller, make_executor
from ilkit.policies.config import PolicyConfig

K = 8


def chunk(query: int, t: int, k: int = K) -> np.ndarray:
    """The q-th chunk, asked at step t: entry j (planned for step t + j) is 100 q + t + j."""
    return (100.0 * query + t + np.arange(k, dtype=np.float32))[:, None]


def run(executor, steps: int = 16):
    """Pushes chunk(q, t) at the q-th query; returns (actions, query steps)."""
    out, queries = [], []
    for t in range(steps):
        if executor.needs_query():
            queries.append(t)
            executor.push(chunk(len(queries), t))
        out.append(float(executor.pop()[0]))
    return out, queries


@pytest.mark.parametrize("name", ["wait", "skip", "rtc"])
@pytest.mark.parametrize("m", [1, 3, 4, 8])
def test_without_delay_wait_skip_and_rtc_are_receding(name, m):
    assert run(make_executor(f"{name}:{m}", K)) == run(make_executor(f"receding:{m}", K))


def test_without_delay_async_is_lerobot_aggregation_with_no_latency():
    acts, q = run(make_executor("async:4", K), steps=8)
    assert q == [0, 4]
    # step 4..7: 0.3 * chunk 1 (asked at 0, entries 104..107) + 0.7 * chunk 2 (asked at 4, entries 204..207)
    assert acts[:4] == [100, 101, 102, 103]
    assert acts[4:] == pytest.approx([0.3 * (100 + s) + 0.7 * (200 + s) for s in range(4, 8)])


@pytest.mark.parametrize("name", ["wait", "skip", "async", "rtc"])
def test_queries_go_out_d_steps_before_every_mth_step_switch(name):
    ex = make_executor(f"{name}:4", K, delay=2)
    _, q = run(ex, steps=16)
    assert q == [0, 2, 6, 10, 14]  # the first chunk is waited for; then each one D = 2 steps before its switch
    assert ex.switches == [0, 4, 8, 12]


def test_delayed_chunks_start_stale_or_at_their_planned_step():
    wait, _ = run(make_executor("wait:4", K, delay=2), steps=8)
    skip, _ = run(make_executor("skip:4", K, delay=2), steps=8)
    # chunk 2 is asked at step 2 and arrives at step 4; until then chunk 1 runs (100 + step)
    assert wait == [100, 101, 102, 103, 202, 203, 204, 205]  # from its first action: planned for steps 2..5
    assert skip == [100, 101, 102, 103, 204, 205, 206, 207]  # from its action for step 4


def test_async_blends_03_old_07_new_where_both_chunks_plan_the_step():
    assert (Async.OLD, Async.NEW) == (0.3, 0.7)
    acts, _ = run(make_executor("async:4", K, delay=2), steps=12)
    # step 4..7: chunk 1 (asked at 0) plans 104..107, chunk 2 (asked at 2) 204..207
    assert acts[4:8] == pytest.approx([0.3 * (100 + s) + 0.7 * (200 + s) for s in range(4, 8)])
    # step 8, 9: the executed chunk (blended) still plans them; chunk 3 (asked at 6) is 308, 309; after that chunk 3 alone
    assert acts[8:10] == pytest.approx([0.3 * (200 + s) + 0.7 * (300 + s) for s in (8, 9)])
    assert acts[10:12] == [310, 311]


def test_an_exhausted_chunk_holds_its_last_action():
    acts, q = run(make_executor("wait:8", K, delay=3), steps=9)  # queries at offset 5: the old chunk covers the delay
    assert q == [0, 5] and acts[5:9] == [105, 106, 107, 205]
    acts, q = run(make_executor("skip:6", K, delay=4), steps=13)  # M + D = 10 > k: chunk 2 runs out after step 9
    assert q == [0, 2, 8]
    assert acts[6:13] == [206, 207, 208, 209, 209, 209, 312]  # held for 2 steps until chunk 3 arrives at step 12


def test_bad_specs_and_delays_are_one_line_errors():
    for spec, delay, msg in [("receding:4", 2, "does not model an inference delay"), ("wait:2", 4, "needs D <= M"),
                             ("rtc:8", 8, "needs 0 <= D < chunk"), ("async:9", 0, "needs 1 <= M <= chunk"),
                             ("temporal", 1, "use wait, skip, async or rtc")]:
        with pytest.raises(IlkitError, match=msg) as e:
            make_executor(spec, K, delay=delay)
        assert "\n" not in str(e.value)
    assert make_executor("rtc", K).steps == K // 2 and make_executor("async:k", K).steps == K
    with pytest.raises(IlkitError, match="inference_delay must be >= 0"):
        EvalConfig(inference_delay=-1)


class Recorder:
    """A fake chunk policy over obs (1, 1) = the env step: the chunk asked at obs t has entries 1000 q + 10 t + j."""

    def __init__(self, chunk: int = K) -> None:
        self.config = PolicyConfig(obs_shape=(1,), action_dim=1, chunk=chunk, n_obs=1, execute="wait:4")
        self.asked: list[int] = []

    def predict_action_chunk(self, obs, generator=None):
        t = int(obs[0, -1, 0])
        self.asked.append(t)
        c = 1000.0 * len(self.asked) + 10 * t + torch.arange(self.config.chunk, dtype=torch.float32)
        return c.view(1, -1, 1).expand(len(obs), -1, -1)


@pytest.mark.parametrize("delay", [1, 2, 4])
def test_the_env_steps_d_times_between_a_query_and_the_use_of_its_chunk(delay):
    pol = Recorder()
    ctrl = Controller(pol, num_envs=1, execute="skip:4", delay=delay)
    acts = [float(ctrl.act(np.array([[float(t)]], np.float32))[0, 0]) for t in range(12)]
    assert pol.asked == [0, 4 - delay, 8 - delay, 12 - delay]
    for q, t in enumerate(pol.asked[1:], 2):  # chunk q was asked at step t; the env saw steps t..t+D-1 on the old one
        assert all(a // 1000 == q - 1 for a in acts[t:t + delay])
        if t + delay < len(acts):
            assert acts[t + delay] == 1000 * q + 10 * t + delay  # first used D steps later, at its entry for that step


@pytest.fixture(scope="module")
def flow_run(fork_dataset, tmp_path_factory):
    run = tmp_path_factory.mktemp("delay") / "flow"
    policy, _ = train_on_dataset(fork_dataset, "flow", TrainConfig(steps=3, batch_size=16, progress=False), run, chunk=K,
                                 hidden=16, depth=1, head_kwargs={"hidden": 16, "depth": 1})
    return policy, run


@pytest.fixture
def flow_policy(flow_run):
    return flow_run[0]


def test_rtc_samples_each_chunk_with_its_first_d_steps_frozen_to_what_executes(flow_policy, monkeypatch):
    pushed: list[tuple[int, np.ndarray, np.ndarray]] = []
    ctrl = Controller(flow_policy, num_envs=2, execute="rtc:4", seed=0, delay=3)
    for ex in ctrl.executors:
        orig = ex.push
        monkeypatch.setattr(ex, "push", lambda c, ex=ex, orig=orig: (pushed.append(
            (ex.t, c.copy(), ex.frozen() if ex.current is not None else None)), orig(c)))
    rng = np.random.default_rng(0)
    acts = np.stack([ctrl.act(rng.normal(size=(2, 6)).astype(np.float32)) for _ in range(13)])  # (T, 2, 1)
    later = [(t, c, f) for t, c, f in pushed if f is not None]
    assert len(later) == 2 * 3  # queries at steps 1, 5, 9 in both envs (and the first at 0)
    for t, c, f in later:
        assert np.array_equal(c[:3], f)  # exactly the frozen actions ...
    env0 = [(t, c) for t, c, f in pushed if f is not None][::2]
    for t, c in env0:
        assert np.array_equal(acts[t:t + 3, 0], c[:3])  # ... which are what the env executes during the delay


def test_rtc_without_delay_equals_receding(flow_policy):
    a, _ = evaluate_policy(flow_policy, "fork", 2, seed=5, execute="rtc:4", num_envs=2)
    b, _ = evaluate_policy(flow_policy, "fork", 2, seed=5, execute="receding:4", num_envs=2)
    assert a.mean_return == b.mean_return and a.mean_length == b.mean_length


def test_evaluate_with_a_delay_names_it_and_refuses_rtc_without_a_sampler(flow_policy, fork_dataset):
    report, results = evaluate_policy(flow_policy, "fork", 2, seed=5, execute="rtc:4", num_envs=2, inference_delay=2)
    assert report.to_json()["inference_delay"] == 2 and len(results) == 2
    assert "inference_delay" not in evaluate_policy(flow_policy, "fork", 1, seed=5, execute="wait:4")[0].to_json()
    mse, _ = train_on_dataset(fork_dataset, "mse", TrainConfig(steps=1, batch_size=8, progress=False), chunk=K, hidden=8, depth=1)
    with pytest.raises(IlkitError, match="policy 'mse' has none: use wait, skip or async"):
        Controller(mse, execute="rtc:4", delay=2)


def cli(monkeypatch, capsys, *args: str) -> tuple[int, str, str]:
    from ilkit.cli import main

    monkeypatch.setattr(sys, "argv", ["ilkit", *args])
    with pytest.raises(SystemExit) as e:
        main()
    out = capsys.readouterr()
    return e.value.code or 0, out.out, out.err


def test_eval_inference_delay_from_the_cli(flow_run, monkeypatch, capsys):
    run = str(flow_run[1])
    code, out, _ = cli(monkeypatch, capsys, "eval", run, "--episodes", "2", "--execute", "rtc:4", "--inference-delay", "2", "--json")
    ev = json.loads(out.strip().splitlines()[-1])
    assert code == 0 and ev["inference_delay"] == 2 and ev["execute"] == "rtc:4" and ev["episodes"] == 2
    code, out, _ = cli(monkeypatch, capsys, "eval", run, "--episodes", "1", "--execute", "async", "--set", "inference_delay=3")
    assert code == 0 and "inference_delay" in out
    for args, msg in [(["--inference-delay", "2"], "does not model an inference delay"),  # the run's own executor: open-loop
                      (["--execute", "wait:2", "--inference-delay", "3"], "needs D <= M"),
                      (["--inference-delay", "-1"], "inference_delay must be >= 0")]:
        code, _, err = cli(monkeypatch, capsys, "eval", run, "--episodes", "1", *args)
        assert code == 2 and msg in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    code, _, err = cli(monkeypatch, capsys, "eval", "--expert", "scripted", "--env", "fork", "--inference-delay", "2")
    assert code == 2 and "apply to policies" in err

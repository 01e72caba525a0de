"""``check_policy``: does a policy keep the contract? In the spirit of Gymnasium's ``check_env``.

Runs a policy on real observations from ``env`` and checks, one requirement at a time, the shapes and
dtypes every head must produce and the executor/reset behaviour every caller relies on. The first broken
requirement raises ``IlkitError`` with one line naming the method, what it returned and what was
expected. Use it on a new head, or on a checkpoint before deploying it::

    from ilkit.policies.check import check_policy
    check_policy(load_policy("runs/fork-flow"), make_env("fork"))
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch

from ilkit.data.schema import ACTION, ACTION_IS_PAD, OBS
from ilkit.errors import IlkitError
from ilkit.envs.spaces import copy_obs, obs_features, split_obs, stack_obs, to_env_action
from ilkit.policies.checkpoint import check_env_compatible


def _fail(what: str) -> None:
    raise IlkitError(f"check_policy: {what}")


def _observations(env: gym.Env, n: int, seed: int) -> list[Any]:
    """n distinct observations (arrays, or an env's dicts of state and images): a reset, then random
    actions (re-resetting if it ends)."""
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out = [copy_obs(obs)]
    while len(out) < n:
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            obs, _ = env.reset(seed=seed + len(out))
        out.append(copy_obs(obs))
    return out


def _history(obs: list[Any], batch: int, n_obs: int, names: dict[str, str]) -> Any:
    """(B, n_obs, ...) windows of consecutive observations: a tensor, or a dict of feature name -> tensor."""
    rows = [stack_obs(obs[i: i + n_obs]) for i in range(batch)]
    stacked = {name: np.stack([split_obs(r, names)[name] for r in rows]) for name in names.values()}
    if len(stacked) == 1:
        return torch.from_numpy(stacked[OBS]).float()
    return {name: torch.from_numpy(v).float() if name == OBS else torch.from_numpy(v) for name, v in stacked.items()}


def _check_chunk(name: str, out: Any, shape: tuple[int, ...], discrete: bool, choices: int | None) -> None:
    if not isinstance(out, torch.Tensor):
        _fail(f"{name} returned {type(out).__name__}; expected a torch.Tensor")
    if tuple(out.shape) != shape:
        _fail(f"{name} returned shape {tuple(out.shape)}; expected {shape}")
    if discrete:
        if out.dtype != torch.int64:
            _fail(f"{name} returned dtype {out.dtype}; a discrete policy must return torch.int64 choices")
        if choices is not None and (out.min() < 0 or out.max() >= choices):
            _fail(f"{name} returned choices in [{int(out.min())}, {int(out.max())}]; expected 0..{choices - 1}")
    else:
        if not out.dtype.is_floating_point:
            _fail(f"{name} returned dtype {out.dtype}; a continuous policy must return floats")
        if not torch.isfinite(out).all():
            _fail(f"{name} returned non-finite actions")


def _check_action(a: Any, da: int, discrete: bool, step: int) -> np.ndarray:
    if not isinstance(a, np.ndarray):
        _fail(f"select_action returned {type(a).__name__} at step {step}; expected a numpy array")
    if a.shape != (da,):
        _fail(f"select_action returned shape {a.shape} at step {step}; expected (Da,) = ({da},)")
    if discrete != np.issubdtype(a.dtype, np.integer):
        _fail(f"select_action returned dtype {a.dtype} at step {step}; expected {'integers' if discrete else 'floats'}")
    return a


def check_policy(policy: Any, env: gym.Env, *, batch: int = 3, samples: int = 2, seed: int = 0) -> list[str]:
    """Checks ``policy`` against the contract on observations from ``env``; returns the checks passed.

    Raises ``IlkitError`` (one line) at the first broken requirement. Leaves the policy reset, with its
    ``config.execute`` and the global torch RNG state as they were.
    """
    passed: list[str] = []
    for attr in ("config", "predict_action_chunk", "sample", "select_action", "reset", "compute_loss"):
        if not hasattr(policy, attr):
            _fail(f"policy {type(policy).__name__} has no {attr!r}; every policy implements the contract in ilkit.policies.policy")
    cfg = policy.config
    k, da, n_obs, discrete = cfg.chunk, cfg.action_dim, cfg.n_obs, cfg.discrete
    check_env_compatible(policy, env, "check_policy")
    passed.append("env compatible")

    obs = _observations(env, batch + max(n_obs, 2 * k + 2) + 1, seed)
    hist = _history(obs, batch, n_obs, obs_features(env.observation_space))  # (B, n_obs, ...), per feature for dicts
    gen = torch.Generator().manual_seed(seed)
    _check_chunk("predict_action_chunk", policy.predict_action_chunk(hist, generator=gen), (batch, k, da), discrete, cfg.action_choices)
    passed.append("predict_action_chunk (B, k, Da)")
    _check_chunk("sample", policy.sample(hist, samples, generator=gen), (batch, samples, k, da), discrete, cfg.action_choices)
    passed.append("sample (B, n, k, Da)")

    chunk = policy.predict_action_chunk(hist, generator=gen)
    with torch.no_grad():
        obs_part = hist if isinstance(hist, dict) else {OBS: hist}
        loss, metrics = policy.compute_loss({**obs_part, ACTION: chunk, ACTION_IS_PAD: torch.zeros(batch, k, dtype=torch.bool)})
    if not (isinstance(loss, torch.Tensor) and loss.dim() == 0 and torch.isfinite(loss)):
        _fail(f"compute_loss returned {loss!r}; expected a finite scalar tensor")
    if not isinstance(metrics, dict) or not all(isinstance(v, (int, float)) for v in metrics.values()):
        _fail(f"compute_loss metrics {metrics!r}; expected a dict of name -> float")
    passed.append("compute_loss (scalar, metrics)")

    original = cfg.execute
    calls = [0]
    inner = policy.predict_action_chunk
    own = policy.__dict__.get("predict_action_chunk")  # an instance-level override to put back afterwards

    def counting(*args: Any, **kwargs: Any) -> torch.Tensor:
        calls[0] += 1
        return inner(*args, **kwargs)

    rng_state = torch.random.get_rng_state()  # the reset check seeds the global RNG; put it back after
    policy.predict_action_chunk = counting  # instance attribute: counts the queries select_action makes
    try:
        # select_action goes through the configured executor: open-loop queries once per k steps,
        # ensembling queries every step. A select_action that skips the executor fails here.
        for spec, expect in (("open-loop", 2), ("temporal:0.01", 2 * k)):
            cfg.execute = spec
            policy.reset()
            calls[0] = 0
            for t in range(2 * k):
                a = _check_action(policy.select_action(obs[t]), da, discrete, t)
                if discrete and not env.action_space.contains(to_env_action(a, env.action_space)):
                    _fail(f"select_action returned {a} at step {t}, outside the env's action space {env.action_space}")
            if calls[0] != expect:
                _fail(f"select_action under {spec} queried the policy {calls[0]} times in {2 * k} steps; expected "
                      f"{expect} (is select_action bypassing the executor?)")
        passed.append("select_action (Da,) through the executor")

        # reset clears every queue and history: after it, the same first observation (and the same
        # random state) must give the same first action as a fresh start, whatever ran in between.
        cfg.execute = original
        torch.manual_seed(seed)
        policy.reset()
        first = policy.select_action(obs[0]).copy()
        for t in range(1, k + 2):
            policy.select_action(obs[-t])  # different observations fill the history and the queue
        torch.manual_seed(seed)
        policy.reset()
        again = policy.select_action(obs[0])
        if not np.allclose(first, again, atol=1e-5):
            _fail(f"after reset(), select_action gave {again} for the first observation, but {first} from a fresh "
                  "start: reset() must clear the executor queue and the observation history")
        passed.append("reset clears state")
    finally:
        del policy.predict_action_chunk
        if own is not None:
            policy.predict_action_chunk = own
        cfg.execute = original
        policy.reset()
        torch.random.set_rng_state(rng_state)
    return passed

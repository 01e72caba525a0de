"""LeRobot's DiffusionPolicy and ACTPolicy timed in LeRobot's own environment, for ``ilkit bench speed``.

Run as a file by that environment's interpreter (it never imports ilkit)::

    .venv-lerobot/bin/python src/ilkit/bench/lerobot_runner.py '{"batches": [1], "repeats": 5, "threads": 2}'

Each policy is built at its default config for a state-based PushT-like task (a 2-dim state, a 16-dim
environment state for the block's keypoints, a 2-dim action), untrained, in eval mode, and one decision
is the chunk it generates from one observation history. Diffusion runs DDIM at ``ddim_steps`` and DDPM
at its ``num_train_timesteps``. Prints one JSON row per line (the ``ilkit bench speed`` row fields) and
nothing else on stdout. Written against LeRobot 0.3.x (``lerobot.policies``; ``lerobot.common.policies``
in older releases).
"""

from __future__ import annotations

import inspect
import json
import statistics
import sys
import time

import torch

STATE, ENV_STATE, ACTION = "observation.state", "observation.environment_state", "action"
DIMS = {STATE: 2, ENV_STATE: 16, ACTION: 2}


def _import(name: str):
    import importlib

    for prefix in ("lerobot.policies", "lerobot.common.policies"):
        try:
            return importlib.import_module(f"{prefix}.{name}")
        except ModuleNotFoundError:
            continue
    raise ModuleNotFoundError(f"lerobot.policies.{name} (nor lerobot.common.policies.{name})")


def _features():
    from lerobot.configs.types import FeatureType, PolicyFeature

    inputs = {STATE: PolicyFeature(type=FeatureType.STATE, shape=(DIMS[STATE],)),
              ENV_STATE: PolicyFeature(type=FeatureType.ENV, shape=(DIMS[ENV_STATE],))}
    return inputs, {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(DIMS[ACTION],))}


def _build(cls, config):
    """The policy, with unit dataset statistics where this LeRobot normalizes inside the policy (0.3.x)."""
    stats = {k: {"min": -torch.ones(d), "max": torch.ones(d), "mean": torch.zeros(d), "std": torch.ones(d)}
             for k, d in DIMS.items()}
    if "dataset_stats" in inspect.signature(cls.__init__).parameters:
        return cls(config, dataset_stats=stats).eval()
    return cls(config).eval()


def _time(fn, repeats: int, budget_s: float = 60.0) -> float:
    """Median seconds of fn() over ``repeats`` calls (fewer when they pass ``budget_s``, at least 2), after one warm-up."""
    fn()
    times: list[float] = []
    start = time.perf_counter()
    while len(times) < repeats and (len(times) < 2 or time.perf_counter() - start < budget_s):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _flops(fn) -> int:
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        fn()
    return int(counter.get_total_flops())


def _row(policy: str, chunk: int, executed: int, batch: int, steps, seconds: float, params: int, flops: int) -> dict:
    return {"system": "lerobot", "policy": policy, "chunk": chunk, "batch": batch, "steps": steps,
            "ms_per_decision": seconds * 1e3, "ms_per_step": seconds * 1e3 / executed, "params": params, "flops": flops}


def diffusion_rows(batches: list[int], repeats: int, ddim_steps: int) -> list[dict]:
    cfg_mod, model_mod = _import("diffusion.configuration_diffusion"), _import("diffusion.modeling_diffusion")
    inputs, outputs = _features()
    rows = []
    for scheduler, steps in (("DDIM", ddim_steps), ("DDPM", None)):
        config = cfg_mod.DiffusionConfig(input_features=inputs, output_features=outputs, noise_scheduler_type=scheduler,
                                         num_inference_steps=steps, device="cpu")
        policy = _build(model_mod.DiffusionPolicy, config)
        steps = steps or config.num_train_timesteps
        params = sum(p.numel() for p in policy.parameters())
        for B in batches:
            batch = {k: torch.randn(B, config.n_obs_steps, DIMS[k]) for k in (STATE, ENV_STATE)}
            decide = lambda: policy.diffusion.generate_actions(batch)  # (B, n_action_steps, 2), the executed chunk  # noqa: E731
            with torch.inference_mode():
                seconds = _time(decide, repeats if scheduler == "DDIM" else max(2, repeats // 5))
                flops = _flops(decide)
            rows.append(_row(f"diffusion ({scheduler.lower()})", config.horizon, config.n_action_steps, B, steps, seconds,
                             params, flops))
    return rows


def act_rows(batches: list[int], repeats: int) -> list[dict]:
    cfg_mod, model_mod = _import("act.configuration_act"), _import("act.modeling_act")
    inputs, outputs = _features()
    config = cfg_mod.ACTConfig(input_features=inputs, output_features=outputs, device="cpu")
    policy = _build(model_mod.ACTPolicy, config)
    params = sum(p.numel() for p in policy.parameters())
    rows = []
    for B in batches:
        batch = {k: torch.randn(B, DIMS[k]) for k in (STATE, ENV_STATE)}
        decide = lambda: policy.model(batch)[0]  # (B, chunk_size, 2)  # noqa: E731
        with torch.inference_mode():
            seconds, flops = _time(decide, repeats), _flops(decide)
        rows.append(_row("act", config.chunk_size, config.n_action_steps, B, None, seconds, params, flops))
    return rows


def main(argv: list[str]) -> None:
    opts = json.loads(argv[1]) if len(argv) > 1 else {}
    torch.set_num_threads(int(opts.get("threads", 2)))
    torch.manual_seed(0)
    batches, repeats = [int(b) for b in opts.get("batches", [1])], int(opts.get("repeats", 5))
    for row in act_rows(batches, repeats) + diffusion_rows(batches, repeats, int(opts.get("ddim_steps", 10))):
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main(sys.argv)

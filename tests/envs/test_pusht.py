import numpy as np
import pytest

from ilkit.envs import make_env, make_expert
from ilkit.errors import IlkitError
from tests.envs.contract import check_adapter


def test_adapter_contract_and_coverage():
    env = check_adapter("pusht")
    assert env.observation_space.shape == (5,) and env.action_space.shape == (2,)
    obs, info = env.reset(seed=0)
    assert 0.0 <= info["coverage"] <= 1.0
    # Park the agent where it is: the block does not move and coverage stays what it was.
    _, reward, term, _, info2 = env.step(obs[:2].astype(np.float32))
    assert info2["coverage"] == pytest.approx(info["coverage"], abs=1e-6) and not term and not info2["is_success"]


def test_render_and_no_scripted_expert():
    env = make_env("pusht", render_mode="rgb_array", size=96)
    env.reset(seed=0)
    assert env.render().shape == (96, 96, 3)
    with pytest.raises(IlkitError, match="no scripted expert"):
        make_expert("pusht", env)

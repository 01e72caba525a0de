"""Every adapter renders evaluation episodes into a video (render_mode='rgb_array')."""

import imageio.v2 as imageio
import numpy as np
import pytest

from ilkit.envs import make_env
from ilkit.eval.video import save_video
from ilkit.rollout.runner import from_env_action, run_episodes


class RandomAgent:
    def __init__(self, space):
        self.space = space
        space.seed(0)

    def reset(self, slot, seed):
        pass

    def act(self, obs, active):
        return np.stack([from_env_action(self.space.sample(), self.space) for _ in obs])


@pytest.mark.parametrize("name, kwargs", [("metaworld/reach-v3", {"size": 48}), ("lunarlander", {}),
                                          ("lunarlander-continuous", {}), ("pusht", {"size": 96})])
def test_eval_video_for_every_adapter(tmp_path, name, kwargs):
    results = run_episodes(lambda: make_env(name, render_mode="rgb_array", **kwargs), lambda envs: RandomAgent(envs[0].action_space),
                           [0], num_envs=1, render_episodes=1, max_steps=4)
    frames = results[0].frames
    assert len(frames) == 5 and frames[0].ndim == 3 and frames[0].dtype == np.uint8
    assert not np.array_equal(frames[0], frames[-1]) or name == "pusht", "the scene moves"
    path = save_video([frames], tmp_path / "ep.gif", fps=10)
    video = imageio.mimread(path)
    assert len(video) >= 5 and video[0].shape[:2] == frames[0].shape[:2]

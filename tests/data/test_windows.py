import numpy as np
import torch

from ilkit.data import ACTION, ACTION_IS_PAD, OBS, EpisodeMeta, StepArrays, Windows


def two_episodes() -> StepArrays:
    # episode 0: steps 0..3, episode 1: steps 4..8; obs and action equal the global step index
    n = 9
    return StepArrays(
        obs=np.arange(n, dtype=np.float32)[:, None],
        action=np.arange(n, dtype=np.float32)[:, None] * 10,
        episode=np.array([0] * 4 + [1] * 5),
        metas=[EpisodeMeta(index=0, length=4), EpisodeMeta(index=1, length=5)],
    )


def test_history_repeats_first_obs_and_chunk_repeats_last_action():
    w = Windows(two_episodes(), n_obs=3, chunk=4)
    assert len(w) == 9
    b = w.batch(torch.tensor([0, 2, 4, 8]))
    assert b[OBS].shape == (4, 3, 1) and b[ACTION].shape == (4, 4, 1) and b[ACTION_IS_PAD].shape == (4, 4)
    assert b[OBS][:, :, 0].tolist() == [[0, 0, 0], [0, 1, 2], [4, 4, 4], [6, 7, 8]]
    assert b[ACTION][:, :, 0].tolist() == [[0, 10, 20, 30], [20, 30, 30, 30], [40, 50, 60, 70], [80, 80, 80, 80]]
    assert b[ACTION_IS_PAD].tolist() == [
        [False, False, False, False],
        [False, False, True, True],
        [False, False, False, False],
        [False, True, True, True],
    ]


def test_windows_never_cross_episodes():
    w = Windows(two_episodes(), n_obs=5, chunk=6)
    b = w.batch(torch.arange(9))
    ep = np.array([0] * 4 + [1] * 5)
    obs_ep = np.where(b[OBS][:, :, 0].numpy() >= 4, 1, 0)
    act_ep = np.where(b[ACTION][:, :, 0].numpy() >= 40, 1, 0)
    assert (obs_ep == ep[:, None]).all() and (act_ep == ep[:, None]).all()


def test_chunk_one_history_one_is_plain_bc():
    w = Windows(two_episodes(), n_obs=1, chunk=1)
    b = w.batch(torch.arange(9))
    assert b[OBS][:, 0, 0].tolist() == list(range(9))
    assert b[ACTION][:, 0, 0].tolist() == [10 * i for i in range(9)]
    assert not b[ACTION_IS_PAD].any()


def test_a_chunk_longer_than_every_episode_is_warned_about(caplog):
    with caplog.at_level("WARNING", logger="ilkit"):
        Windows(two_episodes(), chunk=5)  # the longest episode has 5 steps: the first window is all real
    assert not caplog.records
    with caplog.at_level("WARNING", logger="ilkit"):
        Windows(two_episodes(), chunk=6)
    assert len(caplog.records) == 1 and "chunk 6 is longer than every episode (the longest has 5 steps)" in caplog.text


def test_windows_laid_out_once_and_gathered_per_batch_are_the_same(monkeypatch):
    import ilkit.data.windows as windows

    rng = np.random.default_rng(0)
    steps = StepArrays(obs=rng.standard_normal((9, 3)).astype(np.float32), action=rng.integers(0, 5, (9, 1)),
                       episode=np.array([0] * 4 + [1] * 5), metas=[EpisodeMeta(index=0, length=4), EpisodeMeta(index=1, length=5)],
                       images={"observation.image": rng.integers(0, 255, (9, 4, 4, 3), dtype=np.uint8)})
    idx = torch.tensor([8, 0, 3, 4, 4])
    laid_out = Windows(steps, n_obs=2, chunk=3)
    monkeypatch.setattr(windows, "MATERIALIZE_BYTES", 0)  # too big to lay out: gathered per batch
    gathered = Windows(steps, n_obs=2, chunk=3)
    assert laid_out._laid_out and not gathered._laid_out
    a, b = laid_out.batch(idx), gathered.batch(idx)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) and a[k].dtype == b[k].dtype for k in a)
    assert a[ACTION].dtype == torch.int64 and a["observation.image"].shape == (5, 2, 4, 4, 3)

"""Running episodes: agents (a policy through its controller, an expert), the lockstep and parallel runners."""

from ilkit.rollout.runner import Agent, EpisodeResult, ExpertAgent, NoisyExpertAgent, PolicyAgent, run_episodes

__all__ = ["Agent", "EpisodeResult", "ExpertAgent", "NoisyExpertAgent", "PolicyAgent", "run_episodes"]

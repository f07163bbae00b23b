"""her_lab: DDPG and Hindsight Experience Replay, small enough to read, fast enough to use."""

__version__ = "0.1.0"

"""Exploration noise for DDPG (report section 1.1.3): mu'(s_t) = mu(s_t) + N_t."""

from __future__ import annotations

import enum

import numpy as np


class NoiseKind(enum.StrEnum):
    """Which random process N_t is added to the actor's action."""

    OU = "ou"
    GAUSSIAN = "gaussian"

    @classmethod
    def parse(cls, name: str) -> "NoiseKind":
        try:
            return cls(name)
        except ValueError:
            raise ValueError(
                f"unknown noise {name!r}; choose one of {[k.value for k in cls]}"
            ) from None


class GaussianNoise:
    """Uncorrelated N(0, sigma^2) noise; ``reset`` does nothing (there is no state)."""

    def __init__(self, shape: tuple[int, ...], sigma: float, rng: np.random.Generator):
        self.shape, self.sigma, self.rng = shape, sigma, rng

    def reset(self) -> None:
        pass

    def __call__(self) -> np.ndarray:
        return self.sigma * self.rng.standard_normal(self.shape)


class OrnsteinUhlenbeckNoise:
    """Time-correlated noise: x <- x + theta * (mu - x) * dt + sigma * sqrt(dt) * eps.

    The process reverts to ``mu`` at rate ``theta``, so successive actions are pushed the
    same way for a while, which explores better in physical systems with momentum.
    ``reset`` puts x back at ``mu`` at the start of each episode (Figure 1.1, line 5).
    """

    def __init__(
        self,
        shape: tuple[int, ...],
        sigma: float,
        rng: np.random.Generator,
        theta: float = 0.15,
        mu: float = 0.0,
        dt: float = 1.0,
    ):
        self.shape, self.sigma, self.theta, self.mu, self.dt = shape, sigma, theta, mu, dt
        self.rng = rng
        self.reset()

    def reset(self) -> None:
        self.x = np.full(self.shape, self.mu, dtype=np.float64)

    def __call__(self) -> np.ndarray:
        eps = self.rng.standard_normal(self.shape)
        self.x = self.x + self.theta * (self.mu - self.x) * self.dt + self.sigma * np.sqrt(self.dt) * eps
        return self.x.copy()


def make_noise(
    kind: NoiseKind, shape: tuple[int, ...], sigma: float, rng: np.random.Generator, theta: float = 0.15
) -> GaussianNoise | OrnsteinUhlenbeckNoise:
    """The noise process named by ``kind`` (the report's ``isOUNoise`` switch)."""
    if kind == NoiseKind.OU:
        return OrnsteinUhlenbeckNoise(shape, sigma, rng, theta=theta)
    return GaussianNoise(shape, sigma, rng)

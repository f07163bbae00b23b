import numpy as np
import pytest

from her_lab.noise import GaussianNoise, NoiseKind, OrnsteinUhlenbeckNoise, make_noise


def test_gaussian_statistics(rng):
    noise = GaussianNoise((2,), 0.3, rng)
    x = np.array([noise() for _ in range(20000)])
    assert np.allclose(x.mean(0), 0.0, atol=0.01)
    assert np.allclose(x.std(0), 0.3, atol=0.01)
    # uncorrelated in time
    assert abs(np.corrcoef(x[:-1, 0], x[1:, 0])[0, 1]) < 0.03


def test_ou_mean_reversion(rng):
    noise = OrnsteinUhlenbeckNoise((1,), sigma=0.0, rng=rng, theta=0.15)
    noise.x[:] = 1.0
    values = [noise()[0] for _ in range(10)]
    assert np.allclose(values, 0.85 ** np.arange(1, 11))  # x_{t+1} = (1 - theta) x_t
    noise.reset()
    assert noise.x[0] == 0.0


def test_ou_stationary_statistics_and_correlation(rng):
    theta, sigma = 0.15, 0.2
    noise = OrnsteinUhlenbeckNoise((1,), sigma, rng, theta=theta)
    x = np.array([noise()[0] for _ in range(60000)])[1000:]
    # AR(1) with coefficient (1 - theta): stationary std sigma / sqrt(1 - (1 - theta)^2)
    expected_std = sigma / np.sqrt(1 - (1 - theta) ** 2)
    assert x.std() == pytest.approx(expected_std, rel=0.08)
    assert np.corrcoef(x[:-1], x[1:])[0, 1] == pytest.approx(1 - theta, abs=0.02)


def test_make_noise_and_parse(rng):
    assert isinstance(make_noise(NoiseKind.OU, (1,), 0.2, rng), OrnsteinUhlenbeckNoise)
    assert isinstance(make_noise(NoiseKind.GAUSSIAN, (1,), 0.2, rng), GaussianNoise)
    with pytest.raises(ValueError, match="unknown noise 'pink'"):
        NoiseKind.parse("pink")

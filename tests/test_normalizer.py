import numpy as np

from her_lab.normalizer import IdentityNormalizer, Normalizer


def test_normalizer_matches_numpy(rng):
    data = rng.normal(3.0, 2.0, size=(5000, 4)) * np.array([1, 10, 0.001, 1])
    norm = Normalizer(4, eps=0.01, clip=5.0)
    for chunk in np.array_split(data, 7):
        norm.update(chunk)
    assert np.allclose(norm.mean, data.mean(0))
    assert np.allclose(norm.std, np.maximum(data.std(0), 0.01))
    assert np.allclose(norm.raw_std, data.std(0)) and norm.raw_std[2] < norm.eps  # the third input: below the floor
    x = rng.normal(size=(10, 4)) * 100
    expected = np.clip((x - data.mean(0)) / np.maximum(data.std(0), 0.01), -5, 5)
    assert np.allclose(norm.normalize(x), expected, atol=1e-5)
    assert np.abs(norm.normalize(x)).max() <= 5.0


def test_observation_clip_before_normalising():
    norm = Normalizer(1, obs_clip=200.0)
    norm.update(np.array([[1e6], [-1e6]]))
    assert norm.mean[0] == 0.0 and norm.std[0] == 200.0


def test_state_round_trip(rng):
    a = Normalizer(3)
    a.update(rng.normal(size=(100, 3)))
    b = Normalizer(3)
    b.load_state_dict(a.state_dict())
    x = rng.normal(size=(5, 3))
    assert np.array_equal(a.normalize(x), b.normalize(x))


def test_identity_normalizer_only_clips():
    n = IdentityNormalizer(2)
    n.update(np.ones((3, 2)))
    assert np.array_equal(n.normalize(np.array([[3.0, 500.0]])), np.array([[3.0, 200.0]], dtype=np.float32))


def test_loading_a_fresh_state_forgets_earlier_statistics(rng):
    used, fresh = Normalizer(3), Normalizer(3)
    used.update(rng.normal(5.0, 2.0, size=(100, 3)))
    used.load_state_dict(fresh.state_dict())
    x = rng.normal(size=(4, 3))
    np.testing.assert_allclose(used.normalize(x), fresh.normalize(x))

"""Motor noise: over 1e5 draws, both terms have the statistics of the paper's equation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from l2m_jax import noise

N = 100_000


@pytest.fixture(scope="module")
def draws():
    z_sdn, z_cn = noise.draw(jax.random.PRNGKey(42), (N,))
    return np.asarray(z_sdn, np.float64), np.asarray(z_cn, np.float64)


def test_standard_normal_draws(draws):
    for z in draws:
        assert abs(z.mean()) < 0.015 and abs(z.std() - 1) < 0.01
    assert abs(np.corrcoef(*draws)[0, 1]) < 0.015          # independent terms


def test_signal_dependent_term_is_lognormal(draws):
    z_sdn, _ = draws
    a = 0.5
    out = np.asarray(noise.apply(a, z_sdn, np.zeros(N)))      # (1 + eps_sdn) * a
    eps = out / a - 1
    k = noise.K_SDN
    # LogNormal(0, k) - 1: mean exp(k^2/2) - 1, sd sqrt((exp(k^2) - 1) exp(k^2))
    assert eps.mean() == pytest.approx(np.exp(k**2 / 2) - 1, abs=2e-3)
    assert eps.std() == pytest.approx(np.sqrt((np.exp(k**2) - 1) * np.exp(k**2)), rel=0.02)
    assert np.log1p(eps).std() == pytest.approx(k, rel=0.01)
    assert np.all(1 + eps > 0)


def test_constant_term_is_normal(draws):
    _, z_cn = draws
    out = np.asarray(noise.apply(0.0, np.zeros(N), z_cn))        # eps_cn (clipping ~1e-7 of mass)
    assert abs(out.mean()) < 3 * noise.K_CN / np.sqrt(N)
    assert out.std() == pytest.approx(noise.K_CN, rel=0.01)


def test_noise_scales_with_the_signal(draws):
    z_sdn, _ = draws
    small = np.asarray(noise.apply(0.1, z_sdn, np.zeros(N)))
    large = np.asarray(noise.apply(0.8, z_sdn, np.zeros(N)))
    assert large.std() / small.std() == pytest.approx(8.0, rel=0.02)


def test_clipped_to_the_action_range():
    out = np.asarray(noise.apply(np.full(1000, 0.99), np.full(1000, 3.0), np.full(1000, 3.0)))
    assert out.max() <= 1.0 and np.all(out == 1.0)


def test_jax_and_numpy_paths_agree(draws):
    z_sdn, z_cn = draws
    a = np.linspace(-1, 1, N)
    np.testing.assert_allclose(np.asarray(noise.apply(jnp.asarray(a), jnp.asarray(z_sdn),
                                                      jnp.asarray(z_cn), xp=jnp)),
                               noise.apply(a, z_sdn, z_cn), atol=1e-5)

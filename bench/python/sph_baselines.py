"""The seed talk's SPH scheme in Python, three ways, as baselines for eddy.

Müller, Charypar & Gross 2003 in 2D, exactly as the talk writes it (and as eddy's
`seed-exact-2d` preset runs it):

    rho_i = sum_j m W_poly6(r_ij)                         (self included)
    p_i   = k (rho_i - rho0)                              (unclamped)
    f_i^p = -sum_j m (p_i + p_j) / (2 rho_j) grad W_spiky(r_ij)
    f_i^v =  mu sum_j m (v_j - v_i) / rho_j  lap W_visc(r_ij)
    a_i   = (f_i^p + f_i^v) / rho_i + g
    v += a dt;  x += v dt;  box walls: clamp x, stop the normal velocity (restitution 0)

with W_poly6 = 4/(pi h^8) (h^2 - r^2)^3, grad W_spiky = -30/(pi h^5) (h - r)^2 r_ij/r and
lap W_visc = 40/(pi h^5) (h - r) for r < h (2D constants).

Implementations:
  numpy_allpairs  every pair as N x N arrays (what the talk did first);
  numpy_kdtree    scipy's cKDTree.query_pairs each step, sums with np.add.at / bincount;
  jax_allpairs    the talk's JAX version: jax.vmap over particles, jax.jit over the step
                  (float32, like eddy); on a GPU when JAX finds one.
"""

import numpy as np


class Params:
    """The scheme's constants (SI units)."""

    def __init__(self, mass, h, k, rho0, mu, g, dt, lo, hi):
        self.mass, self.h, self.k, self.rho0, self.mu = mass, h, k, rho0, mu
        self.g = np.asarray(g, dtype=np.float64)
        self.dt = dt
        self.lo, self.hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        self.poly6 = 4.0 / (np.pi * h**8)
        self.spiky_grad = 30.0 / (np.pi * h**5)
        self.visc_lap = 40.0 / (np.pi * h**5)


def walls(x, v, P):
    """Müller's box walls: a particle outside is put back on the wall, its outward velocity
    set to zero (restitution 0)."""
    below, above = x < P.lo, x > P.hi
    x = np.where(below, P.lo, np.where(above, P.hi, x))
    v = np.where((below & (v < 0)) | (above & (v > 0)), 0.0, v)
    return x, v


def numpy_allpairs_step(x, v, P):
    d = x[:, None, :] - x[None, :, :]
    r2 = np.einsum("ijk,ijk->ij", d, d)
    h2 = P.h * P.h
    near = r2 < h2
    rho = P.mass * np.where(near, P.poly6 * (h2 - r2) ** 3, 0.0).sum(axis=1)
    p = P.k * (rho - P.rho0)
    r = np.sqrt(r2)
    pair = near & (r > 0)
    safe_r = np.where(pair, r, 1.0)
    # grad_i W(r_ij) = -C (h - r)^2 d_ij / r
    grad = np.where(pair, -P.spiky_grad * (P.h - safe_r) ** 2 / safe_r, 0.0)[:, :, None] * d
    coefficient = P.mass * (p[:, None] + p[None, :]) / (2.0 * rho[None, :])
    f_pressure = -(coefficient[:, :, None] * grad).sum(axis=1)
    lap = np.where(pair, P.visc_lap * (P.h - safe_r), 0.0)
    f_viscosity = P.mu * ((P.mass / rho[None, :] * lap)[:, :, None] * (v[None, :, :] - v[:, None, :])).sum(axis=1)
    a = (f_pressure + f_viscosity) / rho[:, None] + P.g
    v = v + a * P.dt
    x = x + v * P.dt
    return walls(x, v, P)


def numpy_kdtree_step(x, v, P):
    from scipy.spatial import cKDTree

    n = len(x)
    pairs = cKDTree(x).query_pairs(P.h, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    d = x[i] - x[j]
    r2 = (d * d).sum(axis=1)
    h2 = P.h * P.h
    keep = r2 < h2
    i, j, d, r2 = i[keep], j[keep], d[keep], r2[keep]
    w = P.poly6 * (h2 - r2) ** 3
    rho = P.mass * (P.poly6 * h2**3 + np.bincount(i, w, n) + np.bincount(j, w, n))
    p = P.k * (rho - P.rho0)
    r = np.sqrt(r2)
    ok = r > 0
    safe_r = np.where(ok, r, 1.0)
    grad = np.where(ok, -P.spiky_grad * (P.h - safe_r) ** 2 / safe_r, 0.0)[:, None] * d  # grad_i W_ij
    pp = (p[i] + p[j]) / 2.0
    f = np.zeros_like(x)
    # f_i -= m pp/rho_j grad_i W_ij;  f_j -= m pp/rho_i grad_j W_ji = + m pp/rho_i grad_i W_ij
    np.add.at(f, i, -(P.mass * pp / rho[j])[:, None] * grad)
    np.add.at(f, j, (P.mass * pp / rho[i])[:, None] * grad)
    lap = np.where(ok, P.visc_lap * (P.h - safe_r), 0.0)
    dv = v[j] - v[i]
    np.add.at(f, i, (P.mu * P.mass * lap / rho[j])[:, None] * dv)
    np.add.at(f, j, -(P.mu * P.mass * lap / rho[i])[:, None] * dv)
    a = f / rho[:, None] + P.g
    v = v + a * P.dt
    x = x + v * P.dt
    return walls(x, v, P)


def make_jax_step(P, device=None):
    """The step as one jitted function of (x, v), vmapped over the particles."""
    import jax
    import jax.numpy as jnp

    h, h2 = np.float32(P.h), np.float32(P.h * P.h)
    mass, k, rho0, mu, dt = (np.float32(c) for c in (P.mass, P.k, P.rho0, P.mu, P.dt))
    poly6, spiky, visc = (np.float32(c) for c in (P.poly6, P.spiky_grad, P.visc_lap))
    g, lo, hi = (jnp.asarray(a, dtype=jnp.float32) for a in (P.g, P.lo, P.hi))

    def density(xi, x):
        r2 = jnp.sum((xi - x) ** 2, axis=-1)
        return mass * jnp.sum(jnp.where(r2 < h2, poly6 * (h2 - r2) ** 3, 0.0))

    def acceleration(xi, vi, rhoi, pi, x, v, rho, p):
        d = xi - x
        r2 = jnp.sum(d * d, axis=-1)
        r = jnp.sqrt(r2)
        pair = (r2 < h2) & (r > 0)
        safe_r = jnp.where(pair, r, 1.0)
        grad = jnp.where(pair, -spiky * (h - safe_r) ** 2 / safe_r, 0.0)[:, None] * d
        f_p = -jnp.sum((mass * (pi + p) / (2.0 * rho))[:, None] * grad, axis=0)
        lap = jnp.where(pair, visc * (h - safe_r), 0.0)
        f_v = mu * jnp.sum((mass / rho * lap)[:, None] * (v - vi), axis=0)
        return (f_p + f_v) / rhoi + g

    @jax.jit
    def step(x, v):
        rho = jax.vmap(density, in_axes=(0, None))(x, x)
        p = k * (rho - rho0)
        a = jax.vmap(acceleration, in_axes=(0, 0, 0, 0, None, None, None, None))(x, v, rho, p, x, v, rho, p)
        v = v + a * dt
        x = x + v * dt
        below, above = x < lo, x > hi
        x = jnp.where(below, lo, jnp.where(above, hi, x))
        v = jnp.where((below & (v < 0)) | (above & (v > 0)), 0.0, v)
        return x, v

    def run(x, v, steps):
        x = jax.device_put(jnp.asarray(x, dtype=jnp.float32), device)
        v = jax.device_put(jnp.asarray(v, dtype=jnp.float32), device)
        for _ in range(steps):
            x, v = step(x, v)
        x.block_until_ready()
        return np.asarray(x, dtype=np.float64), np.asarray(v, dtype=np.float64)

    return run


def numpy_runner(step):
    def run(x, v, steps, P):
        x, v = np.array(x, dtype=np.float64), np.array(v, dtype=np.float64)
        for _ in range(steps):
            x, v = step(x, v, P)
        return x, v

    return run

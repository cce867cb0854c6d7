"""Extended Kalman filter of a hop's navigation, vectorised over runs.

State (15): position ``r`` (m), velocity ``v`` (m/s), accelerometer bias ``b_a`` (m/s²),
attitude knowledge error ``δ`` (rotation vector, rad) and gyro bias ``b_g`` (rad/s), all in the
inertial frame:

.. math:: \\mathbf x = (\\mathbf r, \\mathbf v, \\mathbf b_a, \\boldsymbol\\delta,
          \\mathbf b_g) \\in \\mathbb R^{15}

Propagation (one IMU sample of length ``Δt``, specific force ``f`` held over it, as the
IMU's delta-velocity ``f Δt`` is; :mod:`hopmission.guidance.navigation.sensors`): the thrust is
the sensed one, bias-corrected and rotated by the estimated attitude error,

.. math:: \\hat{\\mathbf a} = R(\\hat{\\boldsymbol\\delta})(\\mathbf f - \\hat{\\mathbf b}_a),
          \\quad
          \\hat{\\mathbf r} \\leftarrow \\hat{\\mathbf r} + \\hat{\\mathbf v}\\Delta t
          + \\tfrac12(\\hat{\\mathbf a} + \\mathbf g)\\Delta t^2, \\quad
          \\hat{\\mathbf v} \\leftarrow \\hat{\\mathbf v} + (\\hat{\\mathbf a}
          + \\mathbf g)\\Delta t, \\quad
          \\hat{\\boldsymbol\\delta} \\leftarrow \\hat{\\boldsymbol\\delta}
          - \\hat{\\mathbf b}_g\\Delta t

and the covariance ``P ← Φ P Φᵀ + Q`` with the Jacobian of that step (``[a×]`` the
cross-product matrix; a small rotation ``ε`` of the thrust adds ``ε × â = -[â×] ε``):

.. math:: \\Phi = I + \\begin{pmatrix}
          0 & I\\Delta t & -\\tfrac12 R\\Delta t^2 & -\\tfrac12[\\hat a\\times]\\Delta t^2 & 0\\\\
          0 & 0 & -R\\Delta t & -[\\hat a\\times]\\Delta t & 0\\\\
          0 & 0 & 0 & 0 & 0\\\\
          0 & 0 & 0 & 0 & -I\\Delta t\\\\
          0 & 0 & 0 & 0 & 0 \\end{pmatrix}

.. math:: Q = \\operatorname{diag}\\Big(
          \\sigma_a^2\\Delta t\\begin{pmatrix} \\tfrac14\\Delta t^2 & \\tfrac12\\Delta t\\\\
          \\tfrac12\\Delta t & 1\\end{pmatrix}\\otimes I_3,\\;
          \\sigma_{wa}^2\\Delta t\\,I_3,\\; \\sigma_g^2\\Delta t\\,I_3,\\;
          \\sigma_{wg}^2\\Delta t\\,I_3\\Big)

(the accelerometer's white noise enters through the sample's delta-velocity, so its position
effect is half a sample's worth of it; the biases and the attitude error walk between samples).
These are the truth model's own discrete equations, so the filter is consistent up to the
linearisation of the rotations.

Update with a fix ``z = h(x) + w``, ``w ~ N(0, R_m)`` (``h`` and ``H = ∂h/∂x`` from
:mod:`~hopmission.guidance.navigation.sensors`), in Joseph form (evaluated expanded,
``P - KHP - (KHP)ᵀ + KSKᵀ``, products of rank ``m`` only; the same expression, first-order
insensitive to errors in ``K`` as the factored one is):

.. math:: \\boldsymbol\\nu = \\mathbf z - h(\\hat{\\mathbf x}), \\quad
          S = H P H^\\mathsf T + R_m, \\quad K = P H^\\mathsf T S^{-1}, \\quad
          \\hat{\\mathbf x} \\leftarrow \\hat{\\mathbf x} + K\\boldsymbol\\nu, \\quad
          P \\leftarrow (I - KH) P (I - KH)^\\mathsf T + K R_m K^\\mathsf T

Consistency is measured by the normalised estimation error squared,
``NEES = (x - x̂)ᵀ P⁻¹ (x - x̂)`` (:func:`nees`), χ² with ``rank P`` degrees of freedom when the
filter is consistent.
"""

from __future__ import annotations

import numpy as np

from .geometry import cross_matrix, hold_step, rotation_matrix, wrap_angle

__all__ = ["N_STATE", "POS", "VEL", "ACCEL_BIAS", "ATTITUDE", "GYRO_BIAS", "process_noise",
           "PredictWork", "predict", "update", "nees"]

N_STATE = 15
POS, VEL, ACCEL_BIAS, ATTITUDE, GYRO_BIAS = (slice(i, i + 3) for i in range(0, 15, 3))


def process_noise(imu, dt):
    """Discrete process noise ``Q`` of one sample; see the module docstring.

    Parameters
    ----------
    imu : ImuModel
    dt : float or ndarray, shape (M,)
        Sample length (s), or one per run.

    Returns
    -------
    ndarray, shape (15, 15), or (M, 15, 15) for an array ``dt``
    """
    d = np.asarray(dt, dtype=float)[..., None, None]
    Q = np.zeros(d.shape[:-2] + (N_STATE, N_STATE))
    qa = imu.accel_noise**2 * d
    eye = np.eye(3)
    Q[..., POS, POS] = 0.25 * d * d * qa * eye
    Q[..., POS, VEL] = Q[..., VEL, POS] = 0.5 * d * qa * eye
    Q[..., VEL, VEL] = qa * eye
    Q[..., ACCEL_BIAS, ACCEL_BIAS] = imu.accel_bias_walk**2 * d * eye
    Q[..., ATTITUDE, ATTITUDE] = imu.gyro_noise**2 * d * eye
    Q[..., GYRO_BIAS, GYRO_BIAS] = imu.gyro_bias_walk**2 * d * eye
    return Q


class PredictWork:
    """Work arrays of :func:`predict` for ``M`` runs and a fixed sample length.

    The covariance product ``Φ P Φᵀ`` of small matrices is bound by memory traffic: keeping
    ``Φ``, ``Φᵀ`` (contiguous) and the products in preallocated arrays, and writing only the
    blocks that change from sample to sample, makes it several times cheaper than allocating
    them at every sample.

    Parameters
    ----------
    M : int
        Runs.
    dt : float
        Sample length (s).
    """

    def __init__(self, M, dt):
        self.dt = float(dt)
        d, eye = self.dt, np.eye(3)
        self.F = np.broadcast_to(np.eye(N_STATE), (M, N_STATE, N_STATE)).copy()
        self.F[:, 0:3, 3:6] = d * eye
        self.F[:, 9:12, 12:15] = -d * eye
        self.Ft = self.F.transpose(0, 2, 1).copy()
        self.FP = np.empty_like(self.F)
        self.out = (np.empty_like(self.F), np.empty_like(self.F))

    def transition(self, R, ax):
        """``Φ`` and ``Φᵀ`` with the rotation ``R`` (or the identity, None) and ``[â×]``."""
        d = self.dt
        h2 = 0.5 * d * d
        B = np.empty((len(ax), 3, 6))  # ∂(â)/∂(b_a, δ) = (-R, -[â×]), both rows of Φ
        B[:, :, 0:3] = np.eye(3) if R is None else R
        B[:, :, 3:6] = ax
        Bt = B.transpose(0, 2, 1)
        self.F[:, 0:3, 6:12] = -h2 * B
        self.F[:, 3:6, 6:12] = -d * B
        self.Ft[:, 6:12, 0:3] = -h2 * Bt
        self.Ft[:, 6:12, 3:6] = -d * Bt
        return self.F, self.Ft

    def output(self, P):
        """A product array that is not ``P``."""
        return self.out[1] if self.out[0] is P else self.out[0]


def predict(x, P, f, g, dt, Q, R=None, work=None):
    """Propagate estimates over one IMU sample.

    Parameters
    ----------
    x : ndarray, shape (M, 15)
        Estimates.
    P : ndarray, shape (M, 15, 15)
        Covariances.
    f : ndarray, shape (M, 3)
        Sensed specific force over the sample (m/s²).
    g : float
        Gravity (m/s²), along -z.
    dt : float or ndarray, shape (M,)
        Sample length (s), or one per run.
    Q : ndarray, shape (15, 15) or (M, 15, 15)
        :func:`process_noise` of that ``dt``.
    R : ndarray, shape (M, 3, 3), optional
        ``R(δ̂)`` of the estimates, when already computed; None: computed here, or the
        identity when every ``δ̂`` is zero.
    work : PredictWork, optional
        Work arrays of this ``M`` and ``dt`` (a scalar ``dt`` only); the covariances returned
        are then one of its arrays, overwritten by the next call but one.

    Returns
    -------
    x, P : ndarray
        The propagated estimates and covariances (new arrays, or ``work``'s).
    a : ndarray, shape (M, 3)
        The estimated thrust ``â`` over the sample (m/s²).
    """
    if R is None and x[:, ATTITUDE].any():
        R = rotation_matrix(x[:, ATTITUDE])
    fb = f - x[:, ACCEL_BIAS]
    a = fb if R is None else np.einsum("mij,mj->mi", R, fb)
    d = np.asarray(dt, dtype=float)
    d1 = d if d.ndim == 0 else d[:, None]
    xn = x.copy()
    xn[:, POS], xn[:, VEL] = hold_step(x[:, POS], x[:, VEL], a, g, d1)
    xn[:, ATTITUDE] -= x[:, GYRO_BIAS] * d1
    ax = cross_matrix(a)
    if d.ndim:  # one sample length per run (the samples cut short by a contact)
        d2, eye = d[:, None, None], np.eye(3)
        h2 = 0.5 * d2 * d2
        G = eye if R is None else R
        F = np.broadcast_to(np.eye(N_STATE), P.shape).copy()
        F[:, 0:3, 3:6] = d2 * eye
        F[:, 9:12, 12:15] = -d2 * eye
        F[:, 0:3, 6:9] = -h2 * G
        F[:, 3:6, 6:9] = -d2 * G
        F[:, 0:3, 9:12] = -h2 * ax
        F[:, 3:6, 9:12] = -d2 * ax
        return xn, F @ P @ F.transpose(0, 2, 1) + Q, a
    if work is None:
        work = PredictWork(len(x), float(d))
    F, Ft = work.transition(R, ax)
    np.matmul(F, P, out=work.FP)
    Pn = work.output(P)
    np.matmul(work.FP, Ft, out=Pn)
    Pn += Q
    return xn, Pn, a


def update(x, P, z, z_pred, H, Rm, mask, angles=()):
    """Kalman update of the runs in ``mask`` with one fix each (Joseph form).

    Parameters
    ----------
    x, P : ndarray, shapes (M, 15) and (M, 15, 15)
        Estimates and covariances, updated in place for the runs in ``mask``.
    z, z_pred : ndarray, shape (M, m)
        Measured and predicted fixes.
    H : ndarray, shape (M, m, 15)
        Measurement Jacobians at the estimates.
    Rm : ndarray, shape (m, m)
        Measurement covariance.
    mask : ndarray of bool, shape (M,)
        Runs that take the fix.
    angles : tuple of int, optional
        Rows of ``z`` that are angles (their innovation is wrapped to ``[-π, π)``).

    Returns
    -------
    nu : ndarray, shape (k, m)
        Innovations of the updated runs.
    S : ndarray, shape (k, m, m)
        Their covariances.
    """
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        m = z.shape[1]
        return np.zeros((0, m)), np.zeros((0, m, m))
    if idx.size == len(mask):  # every run: no gathering
        idx = slice(None)
    nu = z[idx] - z_pred[idx]
    for j in angles:
        nu[:, j] = wrap_angle(nu[:, j])
    Hs, Ps = H[idx], P[idx]
    PHt = Ps @ Hs.transpose(0, 2, 1)
    S = Hs @ PHt + Rm
    K = np.linalg.solve(S, PHt.transpose(0, 2, 1)).transpose(0, 2, 1)
    x[idx] += np.einsum("kij,kj->ki", K, nu)
    # the Joseph form (I - KH) P (I - KH)ᵀ + K R Kᵀ, expanded into rank-m products
    B = K @ PHt.transpose(0, 2, 1)
    P[idx] = Ps - B - B.transpose(0, 2, 1) + (K @ S) @ K.transpose(0, 2, 1)
    return nu, S


NEES_RANK_TOL = 1e-10
"""Eigenvalues of ``P`` below this fraction of its largest count as zero in :func:`nees`."""


def nees(err, P):
    """Normalised estimation error squared of each run, on the range of its covariance.

    A covariance can be singular (an error source without process noise drives several states
    through the dynamics alone, and states without any uncertainty have none): the NEES is then
    taken over the eigen-directions of ``P`` with nonzero variance,
    ``Σ_k (u_kᵀ e)² / λ_k`` for ``λ_k > NEES_RANK_TOL · max λ``, χ² with ``rank P`` degrees of
    freedom when the filter is consistent. A covariance whose Cholesky pivots are all above
    that tolerance is of full rank and is solved with its Cholesky factor instead.

    Parameters
    ----------
    err : ndarray, shape (M, 15)
        True minus estimated state.
    P : ndarray, shape (M, 15, 15)
        Covariances.

    Returns
    -------
    values : ndarray, shape (M,)
        The NEES (nan where ``P = 0``).
    dof : ndarray of int, shape (M,)
        The rank of each ``P``.
    """
    try:  # positive definite (the usual case): Cholesky, ``NEES = |L⁻¹ e|²``
        L = np.linalg.cholesky(P)
        d = np.diagonal(L, axis1=1, axis2=2)
        scale = np.diagonal(P, axis1=1, axis2=2).max(axis=1)
        if np.all(d * d > NEES_RANK_TOL * scale[:, None]):  # no pivot near zero: full rank
            w = np.linalg.solve(L, err[..., None])[..., 0]
            return (w * w).sum(axis=1), np.full(len(err), N_STATE)
    except np.linalg.LinAlgError:
        pass
    lam, U = np.linalg.eigh(P)
    keep = lam > NEES_RANK_TOL * lam[:, -1:]
    proj = np.einsum("mij,mi->mj", U, err)
    vals = np.where(keep, proj * proj / np.where(keep, lam, 1.0), 0.0).sum(axis=1)
    dof = keep.sum(axis=1)
    return np.where(dof > 0, vals, np.nan), dof

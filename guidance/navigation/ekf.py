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

Covariance steps (:class:`CovarianceWindow`): a navigated flight propagates the estimates at
every sample but the covariance only every :func:`covariance_period` samples
(:data:`COVARIANCE_RATE`) and whenever it is used (a fix, a NEES, the end of a flight), over
the ``n`` samples since the last step:

.. math:: P \\leftarrow \\Phi_n\\cdots\\Phi_1\\, P\\, (\\Phi_n\\cdots\\Phi_1)^\\mathsf T + Q_n

The product is exact and cheap to form (:func:`transition`): the samples enter only through
``R`` and ``[â×]`` in the two rows of the position and velocity, so it is a weighted sum of them,
kept as running sums. ``Q_n`` (:func:`process_noise` of ``n`` samples) carries each noise
through the constant part of the dynamics; what the error states' walks add to the position
and velocity through the thrust *within* the window is left out (of relative order
``(|â| n Δt)² σ_g² / σ_a²`` against the window's noise; it enters from the next window on).
Why: the ``15 × 15`` product of every IMU sample is the largest cost of a navigated flight;
at 5 Hz it is taken a tenth as often as at a 50 Hz IMU, and the flight, its covariances and its NEES
move by a small fraction of their spread.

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

from dataclasses import dataclass

import numpy as np

from .geometry import cross_matrix, hold_step, rotation_matrix, wrap_angle

__all__ = ["N_STATE", "POS", "VEL", "ACCEL_BIAS", "ATTITUDE", "GYRO_BIAS", "COVARIANCE_RATE",
           "covariance_period", "process_noise", "WindowSums", "transition", "propagate_mean",
           "PredictWork", "ImuStep", "predict", "CovarianceWindow", "Fix", "update", "nees"]

N_STATE = 15
POS, VEL, ACCEL_BIAS, ATTITUDE, GYRO_BIAS = (slice(i, i + 3) for i in range(0, 15, 3))

COVARIANCE_RATE = 5.0
"""Rate (Hz) of the covariance steps of a navigated flight (:class:`CovarianceWindow`): every
``max(1, round(imu_rate / COVARIANCE_RATE))`` IMU samples, and before every use of ``P``; at
the IMU rate or above, a step at every sample."""


def covariance_period(imu_rate):
    """IMU samples per covariance step at the rate ``imu_rate`` (Hz), at least 1."""
    return max(1, round(imu_rate / COVARIANCE_RATE))


def process_noise(imu, dt, n=1):
    """Discrete process noise ``Q_n`` of ``n`` samples; see the module docstring.

    The white noise of the accelerometer carried by the constant position-velocity dynamics
    and the walks of the error states carried by theirs (``δ ← δ - b_g Δt``), summed over the
    samples: for ``n = 1`` the ``Q`` of one sample. The part of the error states' walks that
    reaches the position and velocity *within* the ``n`` samples (through ``R`` and ``[â×]``)
    is left out: it is of relative order ``(|â| n Δt)² σ_g² / σ_a²`` against what is kept.

    Parameters
    ----------
    imu : ImuModel
    dt : float or ndarray, shape (M,)
        Sample length (s), or one per run.
    n : int, optional
        Samples.

    Returns
    -------
    ndarray, shape (15, 15), or (M, 15, 15) for an array ``dt``
    """
    d = np.asarray(dt, dtype=float)[..., None, None]
    Q = np.zeros(d.shape[:-2] + (N_STATE, N_STATE))
    qa = imu.accel_noise**2 * d
    eye = np.eye(3)
    s1 = n * (n - 1) / 2.0  # Σ k and Σ k² over k = 0 … n-1
    s2 = (n - 1) * n * (2 * n - 1) / 6.0
    wg = imu.gyro_bias_walk**2 * d
    Q[..., POS, POS] = (0.25 * n + s1 + s2) * d * d * qa * eye
    Q[..., POS, VEL] = Q[..., VEL, POS] = 0.5 * n * n * d * qa * eye
    Q[..., VEL, VEL] = n * qa * eye
    Q[..., ACCEL_BIAS, ACCEL_BIAS] = n * imu.accel_bias_walk**2 * d * eye
    Q[..., ATTITUDE, ATTITUDE] = (n * imu.gyro_noise**2 * d + s2 * d * d * wg) * eye
    Q[..., ATTITUDE, GYRO_BIAS] = Q[..., GYRO_BIAS, ATTITUDE] = -s1 * d * wg * eye
    Q[..., GYRO_BIAS, GYRO_BIAS] = n * wg * eye
    return Q


@dataclass(frozen=True, eq=False)
class WindowSums:
    """The sums over a window's samples ``j = 1 … n`` that its transition depends on.

    Attributes
    ----------
    n : int or ndarray of int, shape (M,)
        Samples, or one count per run.
    SR, Sa : ndarray, shapes (M, 3, 3) and (M, 3)
        ``S_R = Σ_j R_j`` and ``S_a = Σ_j â_j`` (m/s²).
    DR, Da, Ea : ndarray, shapes (M, 3, 3), (M, 3), (M, 3), optional
        ``D_R = Σ_j (n-j) R_j``, ``D_a = Σ_j (n-j) â_j`` and
        ``E_a = Σ_j (n-j)(n-j-1)/2 â_j``; None: zero (one sample).
    """

    n: object
    SR: np.ndarray
    Sa: np.ndarray
    DR: np.ndarray | None = None
    Da: np.ndarray | None = None
    Ea: np.ndarray | None = None

    def rows(self, rows):
        """The sums of the runs ``rows`` only (``n`` as it is)."""
        return WindowSums(self.n, *(None if x is None else x[rows]
                                    for x in (self.SR, self.Sa, self.DR, self.Da, self.Ea)))


def transition(dt, sums, out=None, out_t=None):
    """The transition ``Φ_n ⋯ Φ_1`` of ``n`` samples from sums over them; see the module docstring.

    The samples ``j = 1 … n`` enter only through ``R_j`` (the rotation of the estimated attitude
    error at the start of sample ``j``) and ``â_j`` (its estimated thrust), in the sums below;
    the product is then exact (the dynamics of the other blocks are constant):

    .. math:: \\Phi_{r,b_a} = -(\\tfrac12\\Delta t^2 S_R + \\Delta t^2 D_R), \\quad
              \\Phi_{v,b_a} = -\\Delta t\\, S_R, \\quad
              \\Phi_{r,\\delta} = -[(\\tfrac12\\Delta t^2 S_a + \\Delta t^2 D_a)\\times],
              \\quad \\Phi_{v,\\delta} = -\\Delta t\\,[S_a\\times],

    .. math:: \\Phi_{r,b_g} = \\Delta t\\,[(\\tfrac12\\Delta t^2 c_1
              + \\Delta t^2 c_2)\\times], \\quad
              \\Phi_{v,b_g} = \\Delta t^2 [c_1\\times], \\quad
              \\Phi_{r,v} = n\\Delta t\\, I, \\quad \\Phi_{\\delta,b_g} = -n\\Delta t\\, I

    with ``c₁ = Σ (j-1) â_j = (n-1) S_a - D_a`` and ``c₂ = Σ (n-j)(j-1) â_j = (n-2) D_a - 2E_a``.
    For ``n = 1`` (``S_R = R``, ``S_a = â``, the others zero) it is the ``Φ`` of one sample.

    Parameters
    ----------
    dt : float or ndarray, shape (M,)
        Sample length (s), or one per run.
    sums : WindowSums
        The window's sample count and sums.
    out, out_t : ndarray, shape (M, 15, 15), optional
        ``Φ`` and ``Φᵀ`` written in place (their other entries must be those of the identity).

    Returns
    -------
    ndarray, shape (M, 15, 15)
        ``Φ``.
    """
    n, SR, Sa, DR, Da, Ea = sums.n, sums.SR, sums.Sa, sums.DR, sums.Da, sums.Ea
    m = len(SR)
    d = np.asarray(dt, dtype=float)
    d2, d1 = (d, d) if d.ndim == 0 else (d[:, None, None], d[:, None])
    n = np.asarray(n)
    n2, n1 = (n, n) if n.ndim == 0 else (n[:, None, None], n[:, None])
    F = np.broadcast_to(np.eye(N_STATE), (m, N_STATE, N_STATE)).copy() if out is None else out

    def put(r, c, B):
        F[:, r:r + 3, c:c + 3] = B
        if out_t is not None:
            out_t[:, c:c + 3, r:r + 3] = np.swapaxes(B, -1, -2)

    eye = np.eye(3)
    put(0, 3, (n2 * d2) * eye)
    put(9, 12, (-n2 * d2) * eye)
    h2 = 0.5 * d2 * d2
    put(0, 6, -h2 * SR if DR is None else -(h2 * SR + (d2 * d2) * DR))
    put(3, 6, -d2 * SR)
    W = np.zeros((m, 2, 2, 3))  # the vectors of the cross-matrix blocks (r, v) × (δ, b_g)
    h1 = 0.5 * d1 * d1
    W[:, 0, 0] = -h1 * Sa if Da is None else -(h1 * Sa + (d1 * d1) * Da)
    W[:, 1, 0] = -d1 * Sa
    if Da is not None:
        c1 = (n1 - 1) * Sa - Da
        c2 = (n1 - 2) * Da - 2.0 * Ea
        W[:, 0, 1] = d1 * (h1 * c1 + (d1 * d1) * c2)
        W[:, 1, 1] = (d1 * d1) * c1
    X = cross_matrix(W)  # (m, 2, 2, 3, 3)
    for i in range(2):
        for j in range(2):
            put(3 * i, 9 + 3 * j, X[:, i, j])
    return F


def propagate_mean(x, f, g, dt, R=None):
    """The estimates over one IMU sample (the mean step of :func:`predict`).

    Parameters
    ----------
    x, f, g, dt, R
        As :func:`predict`.

    Returns
    -------
    x : ndarray, shape (M, 15)
        The propagated estimates (a new array).
    a : ndarray, shape (M, 3)
        The estimated thrust ``â`` over the sample (m/s²).
    R : ndarray, shape (M, 3, 3) or None
        ``R(δ̂)`` used (None: the identity).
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
    return xn, a, R


class PredictWork:
    """Work arrays of :func:`predict` for ``M`` runs and a fixed sample length.

    The covariance product ``Φ P Φᵀ`` of small matrices is bound by memory traffic: keeping
    ``Φ`` and the products in preallocated arrays makes it cheaper than allocating them at
    every sample.

    Parameters
    ----------
    M : int
        Runs.
    dt : float
        Sample length (s).
    """

    def __init__(self, M, dt):
        self.dt = float(dt)
        self.F = np.broadcast_to(np.eye(N_STATE), (M, N_STATE, N_STATE)).copy()
        self.Ft = self.F.copy()
        self.FP = np.empty_like(self.F)
        self.out = (np.empty_like(self.F), np.empty_like(self.F))

    def output(self, P):
        """A product array that is not ``P``."""
        return self.out[1] if self.out[0] is P else self.out[0]

    def transition(self, sums):
        """:func:`transition` of :class:`WindowSums` ``sums`` into ``F`` and ``Ft`` (a
        contiguous ``Φᵀ``: a transposed operand halves the speed of the batched product)."""
        return transition(self.dt, sums, out=self.F, out_t=self.Ft)

    def propagate(self, P, Q):
        """``F P Fᵀ + Q`` into one of the work arrays (``Q`` (15, 15): only its nonzero entries
        are added)."""
        np.matmul(self.F, P, out=self.FP)
        Pn = self.output(P)
        np.matmul(self.FP, self.Ft, out=Pn)
        at = np.flatnonzero(Q)
        flat = Pn.reshape(len(Pn), N_STATE * N_STATE)
        flat[:, at] += Q.reshape(-1)[at]
        return Pn


@dataclass(frozen=True, eq=False)
class ImuStep:
    """One IMU sample of ``M`` runs as the filter propagates it.

    Attributes
    ----------
    f : ndarray, shape (M, 3)
        Sensed specific force over the sample (m/s²).
    dt : float or ndarray, shape (M,)
        Sample length (s), or one per run.
    Q : ndarray, shape (15, 15) or (M, 15, 15)
        :func:`process_noise` of that ``dt``.
    """

    f: np.ndarray
    dt: object
    Q: np.ndarray


def predict(x, P, step, g, R=None, work=None):
    """Propagate estimates and covariances over one IMU sample.

    Parameters
    ----------
    x : ndarray, shape (M, 15)
        Estimates.
    P : ndarray, shape (M, 15, 15)
        Covariances.
    step : ImuStep
        The sample: sensed specific force, length and process noise.
    g : float
        Gravity (m/s²), along -z.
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
    dt, Q = step.dt, step.Q
    xn, a, R = propagate_mean(x, step.f, g, dt, R)
    G = np.broadcast_to(np.eye(3), (len(x), 3, 3)) if R is None else R
    if work is None or np.ndim(dt) or np.ndim(Q) == 3:
        F = transition(dt, WindowSums(1, G, a))
        return xn, F @ P @ F.transpose(0, 2, 1) + Q, a
    work.transition(WindowSums(1, G, a))
    return xn, work.propagate(P, Q), a


class CovarianceWindow:
    """The covariance steps of ``M`` runs over windows of IMU samples.

    The estimates are propagated at every sample (:func:`propagate_mean`); the covariances
    only when they are used (a fix, a NEES, the end of a flight) and every
    :func:`covariance_period` samples, with the exact transition of the samples since the last
    step (:func:`transition`, from sums :meth:`add` keeps) and their process noise
    (:func:`process_noise` of ``n`` samples). One step of ``n`` samples costs about one
    sample's ``Φ P Φᵀ``, which at the IMU rate is the largest cost of a navigated flight.

    Parameters
    ----------
    M : int
        Runs.
    dt : float
        Sample length (s).
    imu : ImuModel
        The process noise.
    """

    def __init__(self, M, dt, imu):
        self.dt, self.imu = float(dt), imu
        self.SR = np.zeros((2, M, 3, 3))  # S_R, D_R
        self.Sa = np.zeros((3, M, 3))  # S_a, D_a, E_a
        self.n = 0
        self.work = PredictWork(M, dt)
        self._noise = {}

    def add(self, R, a):
        """One more sample: ``R(δ̂)`` at its start (None: the identity) and its ``â``.

        The weighted sums of :func:`transition` as running sums of running sums:
        ``D ← D + S`` before ``S ← S + x`` adds ``(n - j)`` times each earlier ``x_j``.
        """
        self.n += 1
        SR, Sa = self.SR, self.Sa
        SR[1] += SR[0]
        SR[0] += np.eye(3) if R is None else R
        Sa[2] += Sa[1]
        Sa[1] += Sa[0]
        Sa[0] += a

    def noise(self, n=None):
        """:func:`process_noise` of ``n`` samples (default: those of the window)."""
        n = self.n if n is None else int(n)
        if n not in self._noise:
            self._noise[n] = process_noise(self.imu, self.dt, n)
        return self._noise[n]

    def state(self, live):
        """A copy of the window's sums, for :meth:`steps` later: ``(n, S_R's, S_a's)`` per run,
        with no samples for the runs not ``live`` (their covariances stay as they are)."""
        n = np.where(live, self.n, 0)
        SR, Sa = self.SR * live[:, None, None], self.Sa * live[:, None]
        return n, SR, Sa

    def steps(self, P, n, SR, Sa):
        """``Φ P Φᵀ + Q_n`` of runs with their own sums (:meth:`state`, concatenated).

        Parameters
        ----------
        P : ndarray, shape (k, 15, 15)
            Covariances at the start of their windows.
        n : ndarray of int, shape (k,)
        SR, Sa : ndarray, shapes (2, k, 3, 3) and (3, k, 3)

        Returns
        -------
        ndarray, shape (k, 15, 15)
            A new array: the same numbers as :meth:`covariance` of each run.
        """
        k = len(P)
        F = np.broadcast_to(np.eye(N_STATE), (k, N_STATE, N_STATE)).copy()
        Ft = F.copy()
        transition(self.dt, WindowSums(n, SR[0], Sa[0], SR[1], Sa[1], Sa[2]), out=F, out_t=Ft)
        Pn = F @ P @ Ft
        Q = np.stack([self.noise(i) for i in range(int(n.max(initial=0)) + 1)])
        Q = Q.reshape(len(Q), N_STATE * N_STATE)
        at = np.flatnonzero(Q.any(axis=0))
        Pn.reshape(k, N_STATE * N_STATE)[:, at] += Q[n][:, at]
        return Pn

    def covariance(self, P, rows=None):
        """The covariances of runs ``rows`` (all: None) at the end of the window's samples.

        Parameters
        ----------
        P : ndarray, shape (M, 15, 15)
            Covariances at the start of the window.
        rows : ndarray of int, optional

        Returns
        -------
        ndarray, shape (k, 15, 15)
            A new array (or, for every run, a work array overwritten by the next call but one).
        """
        if self.n == 0:
            return P.copy() if rows is None else P[rows]
        SR, Sa = self.SR, self.Sa
        sums = WindowSums(self.n, SR[0], Sa[0], SR[1], Sa[1], Sa[2])
        if rows is None:
            self.work.transition(sums)
            return self.work.propagate(P, self.noise())
        F = transition(self.dt, sums.rows(rows))
        return F @ P[rows] @ F.transpose(0, 2, 1) + self.noise()

    def reset(self):
        """Start a new window (after the covariances were stepped to its end)."""
        self.n = 0
        self.SR[...] = 0.0
        self.Sa[...] = 0.0


def _inverse_sym(S):
    """Inverses of symmetric positive definite matrices ``S`` (k, m, m).

    For ``m <= 3`` in closed form (the adjugate over the determinant, from the upper
    triangle), several times faster than a batched LAPACK solve of such small systems.
    """
    m = S.shape[-1]
    if m == 1:
        return 1.0 / S
    if m != 3:
        return np.linalg.inv(S)
    a, b, c = S[:, 0, 0], S[:, 0, 1], S[:, 0, 2]
    d, e, f = S[:, 1, 1], S[:, 1, 2], S[:, 2, 2]
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    D, E, F = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * A + b * B + c * C
    return np.stack([A, B, C, B, D, E, C, E, F], axis=1).reshape(-1, 3, 3) / det[:, None, None]


@dataclass(frozen=True, eq=False)
class Fix:
    """One fix of ``M`` runs: measured and predicted, with its Jacobian and noise.

    Attributes
    ----------
    z, z_pred : ndarray, shape (M, m)
        Measured and predicted fixes.
    H : ndarray, shape (M, m, 15)
        Measurement Jacobians at the estimates.
    Rm : ndarray, shape (m, m)
        Measurement covariance.
    angles : tuple of int, optional
        Rows of ``z`` that are angles (their innovation is wrapped to ``[-π, π)``).
    """

    z: np.ndarray
    z_pred: np.ndarray
    H: np.ndarray
    Rm: np.ndarray
    angles: tuple = ()


def update(x, P, fix, mask):
    """Kalman update of the runs in ``mask`` with one fix each (Joseph form).

    Parameters
    ----------
    x, P : ndarray, shapes (M, 15) and (M, 15, 15)
        Estimates and covariances, updated in place for the runs in ``mask``.
    fix : Fix
        The fix of every run.
    mask : ndarray of bool, shape (M,)
        Runs that take the fix.

    Returns
    -------
    nu : ndarray, shape (k, m)
        Innovations of the updated runs.
    S : ndarray, shape (k, m, m)
        Their covariances.
    """
    z, z_pred, H, Rm, angles = fix.z, fix.z_pred, fix.H, fix.Rm, fix.angles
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
    HP = Hs @ Ps  # (P Hᵀ)ᵀ, contiguous
    S = HP @ Hs.transpose(0, 2, 1) + Rm
    Kt = _inverse_sym(S) @ HP  # Kᵀ = S⁻¹ H P
    K = Kt.transpose(0, 2, 1)
    x[idx] += np.einsum("kji,kj->ki", Kt, nu)
    # the Joseph form (I - KH) P (I - KH)ᵀ + K R Kᵀ, expanded into rank-m products
    B = K @ HP
    C = K @ (S @ Kt)
    C -= B
    C -= B.transpose(0, 2, 1)
    if isinstance(idx, slice):
        P += C
    else:
        P[idx] = Ps + C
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

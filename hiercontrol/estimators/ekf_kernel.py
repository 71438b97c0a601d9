"""The EKF for one robot, compiled (numba): every tick's range check, contacts and window sums
(:func:`tick`) and the filter step (:func:`filter_step`, what :meth:`EKFEstimator._filter` does
for a batch of N), each one call of a few µs where numpy and Python calls took ~100.

The numbers are those of the batched path's libraries, operation for operation, and not merely
close: S is ill-conditioned (a swing foot's variance against the kinematics' noise), so a
rounding change in the covariance grows to 1e-12 in the velocity within a few hundred steps.
So the covariance products are summed in order with a fused multiply-add per term (numpy's
matmul through OpenBLAS's AVX2 kernels), the Cholesky factorisation and the triangular solves
are Eigen's (no FMA; the solves in panels of four rows), and the quaternion steps are MuJoCo's
(``mju_quatIntegrate``, ``mju_normalize4``, ``mju_quat2Mat``, as MuJoCo 4 groups their sums).
``tests/test_ekf_reference.py`` holds the result to a recorded run; ``tests/test_ekf.py``
compares the pieces with numpy, Eigen and MuJoCo directly.

The state lives in three flat arrays that the estimator views as its usual attributes (the
offsets below): ``fs`` floats, ``ist`` integers, ``wk`` the step's work and results; ``cf`` and
``ci`` hold the constants (:func:`pack_constants`). ``cache=True``: a process loads the
machine code numba wrote the first time instead of compiling again (seconds). One file on
purpose: numba's cache of a function is invalidated by changes to its own file only, so a
compiled helper in another module could go stale inside :func:`filter_step`'s cached code.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic
from numpy.typing import ArrayLike

# error_model="numpy": a division by zero gives inf or NaN (caught by the step's finite test)
# instead of raising

GRAVITY = 9.81
SKIP = 1e8  # measurement variance that switches a measurement off
MINVAL = 1e-15  # MuJoCo's mjMINVAL

# fs: the filter's floats
X, COV, QUAT, ROT, BIAS, RSUM, FS_SIZE = 0, 18, 90, 94, 103, 106, 112
# ist: the window's CSUM contact ticks per leg and M ticks, CON the last tick's contacts, OK its
# sensor screen (0: all in range, else OK_SCREENED and a bit per sensor that was), TICKS since
# touchdown per leg, ACC_BAD (the accelerometer failed in the window), SINCE no-contact ticks
CSUM, CON, M, OK, TICKS, ACC_BAD, SINCE, IST_SIZE = 0, 4, 8, 9, 10, 14, 15, 16
OK_SCREENED, OK_ACCEL, OK_Q, OK_QD, OK_FORCE = 1, 2, 4, 8, 16
# wk: S^-1 [H P | y] (2, 5, 8), the innovations (20), the legs' kinematics when Pinocchio gives
# them (4 x foot centre, its velocity, the calf's angular velocity), then scratch
SOLVED, YS, KIN, PRED, BLOCK, WK_SIZE = 0, 80, 100, 136, 208, 308
# cf: scalars, then tables at the offsets ci holds
DT, KP_G, KI_KP, ROLL_R, FK_VAR, LOST_VAR, COV_LIMIT, THRESHOLD = range(8)
CF_HEAD = 8
# ci: scalars, the table offsets into cf, then the legs' joint indices (4 x 3)
EVERY, KMAX, LOST_TICKS, COMPLEMENTARY, CHAINS, REFERENCE = range(6)
O_STEPS, O_ROLL_M, O_FOOT_VAR, O_INFO, O_CHAIN, O_LIMITS = range(6, 12)
CI_LEGS, CI_SIZE = 12, 24
# what filter_step returns, or'ed
FAILED, RECOVER, LOST = 1, 2, 4


@intrinsic
def _fma(typingctx, a, b, c):
    """a * b + c rounded once, as the FMA instruction OpenBLAS's kernels use."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        f64 = ir.DoubleType()
        fnty = ir.FunctionType(f64, [f64, f64, f64])
        fn = builder.module.declare_intrinsic("llvm.fma", [f64], fnty)
        return builder.call(fn, args)

    return sig, codegen


def pack_constants(
    dt, kp_g, ki_over_kp, roll_r, fk_var, lost_var, cov_limit, threshold, steps,
    foot_var_by_ticks, info, kmax, lost_ticks, complementary, reference, chains, lo, hi,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """``cf``, ``ci`` for :func:`tick` and :func:`filter_step`. ``steps``: window length m ->
    (F, F^T, Q_m); ``foot_var_by_ticks``: m -> the foot's process noise by its contact ticks in
    the window; ``info``: (K, 2) velocity information by ticks since touchdown; ``reference``:
    contacts from the reference's stance; ``chains``: per leg the raw indices of hip, thigh,
    calf and hip x, hip y, thigh y, calf z, foot z (None: the caller passes the kinematics in
    ``wk``); ``lo``, ``hi`` the sensors' valid range."""
    every = max(steps)
    ci = np.zeros(CI_SIZE, np.int64)
    ci[EVERY], ci[KMAX], ci[LOST_TICKS] = every, kmax, lost_ticks
    ci[COMPLEMENTARY], ci[CHAINS] = int(complementary), int(chains is not None)
    ci[REFERENCE] = int(reference)
    scalars = [dt, kp_g, ki_over_kp, roll_r, fk_var, lost_var, cov_limit, threshold]
    parts = [np.array(scalars, float)]
    size = CF_HEAD

    def add(a: ArrayLike) -> int:
        nonlocal size
        parts.append(np.asarray(a, float).reshape(-1))
        size += parts[-1].size
        return size - parts[-1].size

    ci[O_STEPS] = add(np.stack([np.stack(steps[m]) for m in range(1, every + 1)]))
    ci[O_ROLL_M] = add([roll_r * (m * dt) for m in range(1, every + 1)])
    ci[O_FOOT_VAR] = add([foot_var_by_ticks[m] + [0.0] * (every - m) for m in range(1, every + 1)])
    ci[O_INFO] = add(info)
    ci[O_LIMITS] = add(np.concatenate((lo, hi)))
    if chains is not None:
        ci[O_CHAIN] = add([c[3:] for c in chains])
        ci[CI_LEGS:] = np.array([c[:3] for c in chains]).reshape(12)
    return np.concatenate(parts), ci


@njit(cache=True, error_model="numpy")
def _normalize4(q, o):
    """``mju_normalize4`` on q[o:o+4]."""
    v0, v1, v2, v3 = q[o], q[o + 1], q[o + 2], q[o + 3]
    norm = math.sqrt((v0 * v0 + v1 * v1) + (v2 * v2 + v3 * v3))
    if norm < MINVAL:
        q[o], q[o + 1], q[o + 2], q[o + 3] = 1.0, 0.0, 0.0, 0.0
    elif abs(norm - 1.0) > MINVAL:
        inv = 1.0 / norm
        q[o], q[o + 1], q[o + 2], q[o + 3] = v0 * inv, v1 * inv, v2 * inv, v3 * inv


@njit(cache=True, error_model="numpy")
def quat_integrate(fs, gx, gy, gz, h):
    """``mju_quatIntegrate(quat, g, h)``, ``mju_normalize4(quat)``, ``mju_quat2Mat(rot, quat)``
    on the quaternion and rotation in ``fs``."""
    norm = math.sqrt(gx * gx + gy * gy + gz * gz)
    if norm < MINVAL:
        t0, t1, t2 = 1.0, 0.0, 0.0
    else:
        inv = 1.0 / norm
        t0, t1, t2 = gx * inv, gy * inv, gz * inv
    angle = h * norm
    if angle == 0:
        b0, b1, b2, b3 = 1.0, 0.0, 0.0, 0.0
    else:
        s = math.sin(angle * 0.5)
        b0, b1, b2, b3 = math.cos(angle * 0.5), t0 * s, t1 * s, t2 * s
    q = QUAT
    _normalize4(fs, q)
    a0, a1, a2, a3 = fs[q], fs[q + 1], fs[q + 2], fs[q + 3]
    fs[q] = (a0 * b0 - a1 * b1) + (-a2 * b2 - a3 * b3)
    fs[q + 1] = (a0 * b1 + a1 * b0) + (a2 * b3 - a3 * b2)
    fs[q + 2] = (a0 * b2 - a1 * b3) + (a2 * b0 + a3 * b1)
    fs[q + 3] = (a0 * b3 + a1 * b2) + (-a2 * b1 + a3 * b0)
    _normalize4(fs, q)
    w, x, y, z = fs[q], fs[q + 1], fs[q + 2], fs[q + 3]
    r = ROT
    if w == 1 and x == 0 and y == 0 and z == 0:
        for k in range(9):
            fs[r + k] = 1.0 if k % 4 == 0 else 0.0
        return
    q00, q01, q02, q03 = w * w, w * x, w * y, w * z
    q11, q12, q13, q22, q23, q33 = x * x, x * y, x * z, y * y, y * z, z * z
    fs[r] = (q00 - q22) + (q11 - q33)
    fs[r + 4] = (q00 + q22) - (q11 + q33)
    fs[r + 8] = (q00 - q22) - (q11 - q33)
    fs[r + 1] = 2 * (q12 - q03)
    fs[r + 2] = 2 * (q13 + q02)
    fs[r + 3] = 2 * (q12 + q03)
    fs[r + 5] = 2 * (q23 - q01)
    fs[r + 6] = 2 * (q13 - q02)
    fs[r + 7] = 2 * (q23 + q01)


@njit(cache=True, error_model="numpy")
def leg_kinematics(vals, w0, w1, w2, cf, ci, kin):
    """Closed-form leg kinematics in the trunk frame (legs like the A1's and Go1's, see
    :func:`~hiercontrol.estimators.ekf_math.leg_chains`): per leg into ``kin[9 j:9 j + 9]``
    the foot centre p, its velocity J(q) qd + w x p and the calf's angular velocity.
    ``vals`` the raw sensor vector, ``w`` the trunk's angular velocity."""
    for j in range(4):
        i1, i2, i3 = ci[CI_LEGS + 3 * j], ci[CI_LEGS + 3 * j + 1], ci[CI_LEGS + 3 * j + 2]
        o = ci[O_CHAIN] + 5 * j
        hx, hy, d, lc, lf = cf[o], cf[o + 1], cf[o + 2], cf[o + 3], cf[o + 4]
        q2, d1, d2, d3 = vals[i2], vals[i1 + 12], vals[i2 + 12], vals[i3 + 12]
        c1, s1, c2, s2 = math.cos(vals[i1]), math.sin(vals[i1]), math.cos(q2), math.sin(q2)
        q23 = q2 + vals[i3]
        w3x, w3z = math.sin(q23) * lf, math.cos(q23) * lf  # calf joint to foot
        w2x, w2z = s2 * lc + w3x, c2 * lc + w3z  # thigh joint to foot
        uy, uz = c1 * d - s1 * w2z, s1 * d + c1 * w2z  # Rx(q1) (w2x, d, w2z), hip to foot
        px, py, pz = hx + w2x, hy + uy, uz
        # thigh and calf: qd_k (R e_y) x (R w_k) = R (qd_k (w_kz, 0, -w_kx)); hip: qd1 e_x x u
        a = d2 * w2z + d3 * w3z
        b = -(d2 * w2x + d3 * w3x)
        d23 = d2 + d3
        k = 9 * j
        kin[k], kin[k + 1], kin[k + 2] = px, py, pz
        kin[k + 3] = a + (w1 * pz - w2 * py)
        kin[k + 4] = -d1 * uz - s1 * b + (w2 * px - w0 * pz)
        kin[k + 5] = d1 * uy + c1 * b + (w0 * py - w1 * px)
        kin[k + 6], kin[k + 7], kin[k + 8] = w0 + d1, w1 + d23 * c1, w2 + d23 * s1


@njit(cache=True, error_model="numpy")
def _matmul(a, ao, b, bo, out, oo, n, k, m, lda, ldb, ldo):
    """out = a b (n x k times k x m, row strides lda, ldb, ldo from offsets ao, bo, oo), each
    sum over k in order with one FMA per term: numpy's matmul through OpenBLAS here."""
    for i in range(n):
        for j in range(m):
            s = a[ao + i * lda] * b[bo + j]
            for t in range(1, k):
                s = _fma(a[ao + i * lda + t], b[bo + t * ldb + j], s)
            out[oo + i * ldo + j] = s


@njit(cache=True, error_model="numpy")
def _cholesky_solve(wk):
    """Eigen's LLT of the 10x10 matrix at wk[BLOCK] (its lower triangle, in place), then
    S^-1 rhs for the 10 x 8 right-hand side at wk[SOLVED], in place; False where S is not
    positive definite (Eigen's test: a pivot <= 0)."""
    a, r = BLOCK, SOLVED
    for k in range(10):
        x = wk[a + 11 * k]
        if k > 0:
            s = wk[a + 10 * k] * wk[a + 10 * k]
            for t in range(1, k):
                s += wk[a + 10 * k + t] * wk[a + 10 * k + t]
            x -= s
        if x <= 0:
            return False
        x = math.sqrt(x)
        wk[a + 11 * k] = x
        for i in range(k + 1, 10):
            if k > 0:
                s = wk[a + 10 * i] * wk[a + 10 * k]
                for t in range(1, k):
                    s += wk[a + 10 * i + t] * wk[a + 10 * k + t]
                wk[a + 10 * i + k] -= s
            wk[a + 10 * i + k] /= x
    # L y = b, then L^T x = y: Eigen's triangular_solve_matrix, panels of 4 rows solved
    # element by element, each panel's result subtracted from the rows below (above) as one sum
    for c in range(8):
        for p0 in range(0, 10, 4):
            p1 = min(p0 + 4, 10)
            for i in range(p0, p1):
                v = wk[r + 8 * i + c] * (1.0 / wk[a + 11 * i])
                wk[r + 8 * i + c] = v
                for t in range(i + 1, p1):
                    wk[r + 8 * t + c] -= v * wk[a + 10 * t + i]
            for t in range(p1, 10):
                s = wk[a + 10 * t + p0] * wk[r + 8 * p0 + c]
                for q in range(p0 + 1, p1):
                    s += wk[a + 10 * t + q] * wk[r + 8 * q + c]
                wk[r + 8 * t + c] -= s
        top = 10
        while top > 0:
            lo = max(top - 4, 0)
            for i in range(top - 1, lo - 1, -1):
                s = 0.0
                for t in range(i + 1, top):
                    s += wk[a + 10 * t + i] * wk[r + 8 * t + c]
                wk[r + 8 * i + c] = (wk[r + 8 * i + c] - s) * (1.0 / wk[a + 11 * i])
            for t in range(lo):
                s = wk[a + 10 * lo + t] * wk[r + 8 * lo + c]
                for q in range(lo + 1, top):
                    s += wk[a + 10 * q + t] * wk[r + 8 * q + c]
                wk[r + 8 * t + c] -= s
            top = lo
    return True


@njit(cache=True, error_model="numpy")
def tick(vals, stance, fs, ist, cf, ci, contacts, ok):
    """Every tick: the range check of the raw sensor vector ``vals`` (``ok`` 0; returns 1,
    changing nothing, where a reading is out of range or NaN), the contacts into ``contacts``
    (1, 4): the reference's ``stance`` (1, 4) or the force sensors (a broken one: the
    reference, else the last tick's), and the window's sums. ``ok``: the screen's bits after
    :meth:`EKFEstimator._screen` replaced the bad readings."""
    if ok == 0:
        lo = ci[O_LIMITS]
        for i in range(34):
            if not (cf[lo + i] <= vals[i] <= cf[lo + 34 + i]):  # NaN fails every comparison
                return 1
    con = contacts[0]
    if ci[REFERENCE] and stance is not None:
        for j in range(4):
            con[j] = stance[0, j]
    else:
        for j in range(4):
            con[j] = vals[30 + j] > cf[THRESHOLD]
        if ok and not ok & OK_FORCE:
            if stance is not None:
                for j in range(4):
                    con[j] = stance[0, j]
            else:
                for j in range(4):
                    con[j] = ist[CON + j] != 0
    for j in range(4):
        ist[CON + j] = con[j]
        ist[CSUM + j] += con[j]
    for k in range(6):
        fs[RSUM + k] += vals[k]
    ist[M] += 1
    ist[OK] = ok
    if ok and not ok & OK_ACCEL:
        ist[ACC_BAD] = 1
    return 0


@njit(cache=True, error_model="numpy")
def filter_step(vals, fs, ist, cf, ci, wk, out):
    """One filter step of one robot over the window in ``fs[RSUM]``, ``ist[CSUM]``; ``vals``
    this tick's (screened) raw sensor vector. Updates ``fs``, ``ist``; writes S^-1 [H P | y] and
    the innovations to ``wk`` and the output (position, body velocity, gravity, quaternion) to
    ``out`` (1, 13). Returns FAILED | RECOVER | LOST bits: :meth:`EKFEstimator._filter`'s
    branches (LLT failed, reset the robot, no contact for long)."""
    m = ist[M]
    if not 1 <= m <= ci[EVERY]:  # the tables below are indexed by m, unchecked
        raise ValueError("filter_step: the window must hold 1 to update_every ticks")
    dt = cf[DT]
    h = m * dt
    inv = 1.0 / m
    g0, g1, g2 = fs[RSUM] * inv, fs[RSUM + 1] * inv, fs[RSUM + 2] * inv
    a0, a1, a2 = fs[RSUM + 3] * inv, fs[RSUM + 4] * inv, fs[RSUM + 5] * inv
    ist[M] = 0
    for k in range(6):
        fs[RSUM + k] = 0.0
    b0, b1, b2 = fs[BIAS], fs[BIAS + 1], fs[BIAS + 2]
    w0, w1, w2 = vals[0] - b0, vals[1] - b1, vals[2] - b2  # omega, before the bias update
    gx, gy, gz = g0 - b0, g1 - b1, g2 - b2
    for j in range(4):
        c, t = ist[CSUM + j], TICKS + j
        ist[t] = min(ist[t] + m if c == m else c, ci[KMAX]) if ist[CON + j] else 0
    acc_bad = ist[ACC_BAD] != 0

    # orientation; Mahony's error as (a x up) kp / g, up the last step's third row of R
    if ci[COMPLEMENTARY]:
        e0 = e1 = e2 = 0.0
        if not acc_bad:
            k = cf[KP_G]
            u0, u1, u2 = fs[ROT + 6], fs[ROT + 7], fs[ROT + 8]
            e0, e1, e2 = (a1 * u2 - a2 * u1) * k, (a2 * u0 - a0 * u2) * k, (a0 * u1 - a1 * u0) * k
        kb = cf[KI_KP] * m * dt
        fs[BIAS], fs[BIAS + 1], fs[BIAS + 2] = b0 - kb * e0, b1 - kb * e1, b2 - kb * e2
        gx, gy, gz = gx + e0, gy + e1, gz + e2
    quat_integrate(fs, gx, gy, gz, h)
    r00, r01, r02 = fs[ROT], fs[ROT + 1], fs[ROT + 2]
    r10, r11, r12 = fs[ROT + 3], fs[ROT + 4], fs[ROT + 5]
    r20, r21, r22 = fs[ROT + 6], fs[ROT + 7], fs[ROT + 8]

    # process: x' = F x + b a, a the window's mean world acceleration (gravity removed)
    ax = ay = az = 0.0
    if not acc_bad:
        ax = r00 * a0 + r01 * a1 + r02 * a2
        ay = r10 * a0 + r11 * a1 + r12 * a2
        az = r20 * a0 + r21 * a1 + r22 * a2 - GRAVITY
    hh = 0.5 * h * h
    dpx, dpy, dpz = h * fs[X + 3] + hh * ax, h * fs[X + 4] + hh * ay, h * fs[X + 5] + hh * az
    fs[X] += dpx
    fs[X + 1] += dpy
    fs[X + 2] += dpz
    fs[X + 3] += h * ax
    fs[X + 4] += h * ay
    fs[X + 5] += h * az
    for k in range(6, 18, 3):
        fs[X + k] -= dpx
        fs[X + k + 1] -= dpy
        fs[X + k + 2] -= dpz

    # the covariance F P F^T + Q_m, the feet's process noise of this window on its diagonal
    st = ci[O_STEPS] + 108 * (m - 1)  # F, F^T, Q_m
    for b in range(2):
        _matmul(cf, st, fs, COV + 36 * b, wk, BLOCK, 6, 6, 6, 6, 6, 6)
        _matmul(wk, BLOCK, cf, st + 36, wk, PRED + 36 * b, 6, 6, 6, 6, 6, 6)
        for k in range(36):
            wk[PRED + 36 * b + k] += cf[st + 72 + k]
    fv = ci[O_FOOT_VAR] + (m - 1) * (ci[EVERY] + 1)
    for j in range(4):
        v, k = cf[fv + ist[CSUM + j]], PRED + 14 + 7 * j  # (2 + j, 2 + j) of each block
        wk[k] += v
        wk[k + 36] += v
        ist[CSUM + j] = 0  # the next window's
    if acc_bad:  # dead reckoning without the IMU: uncertain
        for b in range(2):
            for k in range(36):
                wk[PRED + 36 * b + k] += 1e4 * cf[st + 72 + k]
        ist[ACC_BAD] = 0

    # leg kinematics (trunk frame); per leg, in the world frame: the rolling foot's centre
    # moves by r (w x e_z) h and the innovation of its position; the stance feet's
    # velocities summed with their information weights (horizontal, vertical)
    if ci[CHAINS]:
        leg_kinematics(vals, w0, w1, w2, cf, ci, wk[KIN : KIN + 36])
    rm = cf[ci[O_ROLL_M] + m - 1]
    w_h = w_v = shx = shy = shz = ohx = ohy = ohz = svx = svy = svz = 0.0
    ys = wk[YS : YS + 20]  # x of the velocity and the feet, then z, then y, then 0 for z's
    for j in range(4):
        o = ci[O_INFO] + 2 * ist[TICKS + j]
        wh, wv = cf[o], cf[o + 1]
        w_h += wh
        w_v += wv
        q = KIN + 9 * j
        fx, fy, fz, ux, uy, uz = wk[q], wk[q + 1], wk[q + 2], wk[q + 3], wk[q + 4], wk[q + 5]
        ox, oy, oz = wk[q + 6], wk[q + 7], wk[q + 8]
        shx, shy, shz = shx + wh * ux, shy + wh * uy, shz + wh * uz
        ohx, ohy, ohz = ohx + wh * ox, ohy + wh * oy, ohz + wh * oz
        svx, svy, svz = svx + wv * ux, svy + wv * uy, svz + wv * uz
        k = X + 6 + 3 * j
        ex = fs[k] + (r10 * ox + r11 * oy + r12 * oz) * rm
        ey = fs[k + 1] - (r00 * ox + r01 * oy + r02 * oz) * rm
        fs[k], fs[k + 1] = ex, ey
        ys[1 + j] = r00 * fx + r01 * fy + r02 * fz - ex
        ys[11 + j] = r10 * fx + r11 * fy + r12 * fz - ey
        ys[6 + j] = r20 * fx + r21 * fy + r22 * fz - fs[k + 2]
    r, dh, dv = cf[ROLL_R], max(w_h, 1e-12), max(w_v, 1e-12)
    sh0, sh1 = r00 * shx + r01 * shy + r02 * shz, r10 * shx + r11 * shy + r12 * shz
    oh0, oh1 = r00 * ohx + r01 * ohy + r02 * ohz, r10 * ohx + r11 * ohy + r12 * ohz
    sv2 = r20 * svx + r21 * svy + r22 * svz
    vx, vy, vz = fs[X + 3], fs[X + 4], fs[X + 5]
    ys[0], ys[10], ys[5] = (oh1 * r - sh0) / dh - vx, (-oh0 * r - sh1) / dh - vy, -sv2 / dv - vz
    for k in range(15, 20):
        ys[k] = 0.0
    skip = 1.0 / SKIP
    var_h, var_v, var_f = 1.0 / max(w_h, skip), 1.0 / max(w_v, skip), cf[FK_VAR]

    # no stance foot, broken joint sensors: as _degraded
    status = 0
    none = w_v == 0
    screened = ist[OK] & OK_SCREENED
    if screened or none:
        since = ist[SINCE] + m if none else 0
        ist[SINCE] = since
        if none and since > ci[LOST_TICKS]:  # a weak v = 0 keeps dead reckoning bounded
            var_h = var_v = cf[LOST_VAR]
            ys[0], ys[10], ys[5] = -vx, -vy, -vz
            status |= LOST
        if screened and not (ist[OK] & OK_Q and ist[OK] & OK_QD):  # the kinematics need q, qd
            var_h = var_v = SKIP
            ys[0] = ys[10] = ys[5] = 0.0
        if screened and not ist[OK] & OK_Q:
            var_f = SKIP
            for j in range(4):
                ys[1 + j] = ys[6 + j] = ys[11 + j] = 0.0
    elif ist[SINCE]:
        ist[SINCE] = 0

    # S = H P H^T + R per axis block, both blocks in one block-diagonal 10x10 as the batched
    # path factorises it; the right-hand side [H P | y]
    for i in range(10):
        for j in range(10):
            wk[BLOCK + 10 * i + j] = 0.0
    for b in range(2):
        for i in range(5):
            for j in range(5):
                wk[BLOCK + 10 * (5 * b + i) + 5 * b + j] = wk[PRED + 36 * b + 6 * (1 + i) + 1 + j]
            wk[BLOCK + 11 * (5 * b + i)] += 0.0 if i == 0 else var_f
            for c in range(6):
                wk[SOLVED + 8 * (5 * b + i) + c] = wk[PRED + 36 * b + 6 * (1 + i) + c]
    wk[BLOCK] += var_h
    wk[BLOCK + 55] += var_v
    for i in range(10):
        wk[SOLVED + 8 * i + 6], wk[SOLVED + 8 * i + 7] = ys[i], ys[10 + i]
    if not _cholesky_solve(wk):
        for k in range(72):
            fs[COV + k] = wk[PRED + k]
        status |= FAILED | RECOVER
    else:
        # P H^T S^-1 [H P | y]: the covariance's decrease and the state's correction
        for b in range(2):
            p, s = PRED + 36 * b, SOLVED + 40 * b
            for i in range(6):
                for c in range(8):
                    g = wk[p + 6 * i + 1] * wk[s + c]
                    for t in range(1, 5):
                        g = _fma(wk[p + 6 * i + 1 + t], wk[s + 8 * t + c], g)
                    if c < 6:
                        fs[COV + 36 * b + 6 * i + c] = wk[p + 6 * i + c] - g
                    elif b == 0:
                        fs[X + 3 * i + c - 6] += g
                    elif c == 6:
                        fs[X + 3 * i + 2] += g
    # rounding drifts P from symmetric
    for b in range(2):
        o = COV + 36 * b
        for i in range(6):
            for j in range(i + 1, 6):
                v = (fs[o + 6 * i + j] + fs[o + 6 * j + i]) * 0.5
                fs[o + 6 * i + j] = fs[o + 6 * j + i] = v
    total = 0.0
    for k in range(18):
        total += fs[X + k]
    lim = cf[COV_LIMIT]  # NaN fails every comparison
    fine = math.isfinite(total)
    for k in range(12):
        d = fs[COV + 7 * (k % 6) + 36 * (k // 6)]
        fine = fine and 0 < d < lim
    if not fine:
        status |= RECOVER
    if status & RECOVER:
        return status
    # the output: position, velocity in the body frame R^T v, gravity -R^T e_z, orientation
    vx, vy, vz = fs[X + 3], fs[X + 4], fs[X + 5]
    o = out[0]
    o[0], o[1], o[2] = fs[X], fs[X + 1], fs[X + 2]
    o[3] = r00 * vx + r10 * vy + r20 * vz
    o[4] = r01 * vx + r11 * vy + r21 * vz
    o[5] = r02 * vx + r12 * vy + r22 * vz
    o[6], o[7], o[8] = -r20, -r21, -r22
    for k in range(4):
        o[9 + k] = fs[QUAT + k]
    return status


def warm_up(cf: np.ndarray, ci: np.ndarray) -> None:
    """Compile :func:`tick` and :func:`filter_step` (or load them from numba's cache) for the
    argument types the estimator passes, on throw-away arrays, so that no tick waits for the
    compiler."""
    fs, ist, vals, con = np.zeros(FS_SIZE), np.zeros(IST_SIZE, np.int64), np.zeros(34), None
    fs[QUAT] = 1.0
    frozen = np.ones((1, 4), bool)
    frozen.flags.writeable = False  # a reference's stance flags may be a read-only view
    for stance in (None, np.ones((1, 4), bool), frozen):
        con = np.empty((1, 4), bool)
        tick(vals, stance, fs, ist, cf, ci, con, OK_SCREENED)
    filter_step(vals, fs, ist, cf, ci, np.zeros(WK_SIZE), np.zeros((1, 13)))

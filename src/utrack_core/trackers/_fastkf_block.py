"""ByteTrack's Kalman predict and update on its (position, velocity) 2x2 blocks.

With fixed measurement noise (plain ByteTrack, and the ``"scaled"`` variant) every matrix
of ByteTrack's filter keeps one structure for a track's whole life: ``P0``, ``Q`` and
``R`` are diagonal, ``F = [[I, I], [0, I]]`` and ``H = [I 0]``, so the 8x8 covariance is
made of four independent symmetric 2x2 blocks, one per measured coordinate ``k`` (its
position ``k`` and velocity ``4 + k``): the entries ``P[k, k]``, ``P[k, 4 + k]`` (=
``P[4 + k, k]``) and ``P[4 + k, 4 + k]``; every other entry is zero, and the innovation
covariance ``S = H P H^T + R`` is diagonal. These kernels do the steps of
:func:`._fastkf.predict_xyah` and :func:`._fastkf.update_rows` (the reference) on those
entries alone, elementwise over (K, 4) or (K, 2, 2, 4) arrays, instead of on the (K, 8, 8)
matrices: the block entries are gathered as a (16, K) array (one contiguous row per entry,
so each step is a NumPy call over contiguous memory), updated, and written back.

Same bits as the reference, by construction (``tests/trackers/test_fastkf_block.py``
checks it on random streams against the reference kernels and through the trackers):

- every product of the reference's matrix products has one factor that is an exact zero
  except one term per entry, so each entry is that one product (a fused multiply-add or
  a sum with exact zeros gives the same rounding), computed here with the same operands
  in the same order (``(K R) K^T`` as ``(k_i r) k_j``);
- the reference's solve with an all-diagonal ``S`` is the division ``P[k, :] / S_kk``
  (:func:`._fastkf.solve_spd4`), as here;
- the symmetrisations: ``(x + x) / 2 == x`` exactly on the diagonal blocks (and in the
  prediction, whose result is already symmetric), so only the update's cross term
  ``(a + b) / 2`` is computed (for ``|x|`` above ~9e307 the reference's ``x + x``
  overflows to inf and these kernels keep ``x``: no covariance comes near);
- entries off the blocks are never written: they stay ``+0.0``, as in the reference,
  whose ``+0.0 - (+-0.0)`` and ``+0.0 + (+-0.0)`` there are ``+0.0`` again.

They are valid only while that structure holds: a covariance with another nonzero entry
or an ``R`` with an off-diagonal entry gives other results (wrong ones). The back-end
hands them to a tracker only when it asks for them (:func:`._backend.kernels` with
``block_cov=True``); ByteTrack does so when its measurement noise is ``"fixed"`` or
``"scaled"`` (diagonal ``R`` and initial covariances). Inputs are trusted; nothing here
validates, except that covariances must be C-contiguous (K, 8, 8) arrays (the track
store's are; the entries are written back through a flat view), else ``ValueError``.
"""

from __future__ import annotations

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ._fastkf import predict_masked, q_weights

__all__ = ["BLOCK_INDEX", "predict_xyah", "update_rows"]

#: Flat indices into a (8, 8) covariance of the block entries, in (2, 2, 4) order:
#: ``[row is velocity, column is velocity, k]`` -> ``P[4 * bi + k, 4 * bj + k]``.
BLOCK_INDEX = (
    32 * np.arange(2)[:, None, None] + 4 * np.arange(2)[None, :, None] + 9 * np.arange(4)
).reshape(16)


def _flat(cov: FloatArray) -> FloatArray:
    """`cov` (K, 8, 8) as a (K, 64) view (writes go through); ValueError if not C-contiguous."""
    if not cov.flags.c_contiguous:
        raise ValueError("the block Kalman kernels need C-contiguous (K, 8, 8) covariances")
    return cov.reshape(len(cov), 64)


def _predict_all(mean: FloatArray, cov: FloatArray, q_args: tuple[float, float, float, float]
                 ) -> None:
    """One frame of :func:`._fastkf.predict_cv` with ByteTrack's Q, every row, in place.

    The reference adds the velocity rows onto the position rows, then the velocity
    columns onto the position columns, then Q on the diagonal: ``P_pp <- ((P_pp + P_vp)
    + (P_pv + P_vv)) + q_p``, ``P_pv = P_vp <- P_pv + P_vv``, ``P_vv <- P_vv + q_v``
    (``P_vp == P_pv`` bit for bit: every step leaves P exactly symmetric).
    """
    # q_diag_xyah(mean).T built as (8, T) rows (contiguous): the same products, from the
    # state before the step as the reference
    weights, offsets = q_weights(*q_args)
    q = weights[:, None] * mean[:, 3]
    q += offsets[:, None]
    np.square(q, out=q)
    mean[:, :4] += mean[:, 4:]
    flat = _flat(cov)
    b = flat.T[BLOCK_INDEX]  # (16, T): one row per block entry, contiguous
    pp, pv, vp, vv = b[0:4], b[4:8], b[8:12], b[12:16]
    np.add(pv, vv, out=vp)  # the new cross term
    pp += pv
    pp += vp
    pp += q[:4]
    vv += q[4:]
    pv[...] = vp
    flat.T[BLOCK_INDEX] = b


def predict_xyah(
    mean: FloatArray,
    cov: FloatArray,
    weight_position: float,
    weight_velocity: float,
    aspect_std: float,
    aspect_velocity_std: float,
    gap: int,
    mask: BoolArray | None,
) -> None:
    """:func:`._fastkf.predict_xyah` of block-structured covariances (same bits, in place)."""
    args = (weight_position, weight_velocity, aspect_std, aspect_velocity_std)
    predict_masked(mean, cov, gap, mask, lambda m, c: _predict_all(m, c, args))


def update_rows(
    mean: FloatArray, cov: FloatArray, rows: IntArray, z: FloatArray, R: FloatArray
) -> None:
    """:func:`._fastkf.update_rows` of block-structured covariances and diagonal `R`.

    `R` is (K, 4, 4), or its diagonals as a (4, K) array (what ByteTrack builds).

    In block form (``b[bi, bj]`` the (4, K) entries ``P[4 bi + k, 4 bj + k]``, so ``b[0]``
    is ``H P``; ``r`` the diagonal of `R`): ``S = b_pp + r``, the gain ``g = b[0] / S``
    ((2, 4, K): ``[K_pk; K_vk]``), ``left = b - g_bi (H P)_bj``, the Joseph form ``left -
    left_bi,p g_bj + (g_bi r) g_bj``, symmetrised; the mean gains ``g y`` with the
    innovation ``y = z - H x``. Those are the reference's operations entry by entry
    (module docstring).
    """
    k = len(rows)
    if k == 0:
        return
    flat = _flat(cov).reshape(-1)
    idx = rows * 64
    idx = idx + BLOCK_INDEX[:, None]  # (16, K): flat positions of the block entries
    b = flat.take(idx).reshape(2, 2, 4, k)  # [row block, column block, coordinate, row]
    hp = b[0]
    r = R if R.ndim == 2 else R.reshape(k, 16)[:, ::5].T  # (4, K)
    g = hp / (hp[0] + r)  # the reference's S^-1 H P for a diagonal S
    # The states as (8, K) rows, like the blocks (ndarray.take: faster than fancy indexing;
    # z.T is contiguous when z comes from det_xyah, which builds it per coordinate).
    m = mean.T.take(rows, 1)
    innovation = z.T - m[:4]
    m += (g * innovation).reshape(8, k)
    left = g[:, None] * hp[None]  # P - K H P: b[bi] - g_bi (H P), both row blocks at once
    np.subtract(b, left, out=left)
    new = left - left[:, 0:1] * g[None]  # (I - K H) P (I - K H)^T
    gr = g * r
    new += gr[:, None] * g[None]  # + (K R) K^T
    cross = new[0, 1]  # symmetrised; (x + x) / 2 == x on the diagonal blocks
    cross += new[1, 0]
    cross *= 0.5
    new[1, 0] = cross
    mean[rows] = m.T
    flat[idx] = new.reshape(16, k)

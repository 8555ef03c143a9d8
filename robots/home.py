"""A computed home posture for an arm that has none: well inside the limits and far from singular.

The score of a posture ``q`` is ``sigma_min(J(q))``, the smallest singular value of the tool
Jacobian (``LOCAL_WORLD_ALIGNED``, six rows when the arm has six or more joints, else the three
angular rows): the distance to the nearest singularity in the sense of Yoshikawa / Nakamura. The
candidates are the middle of the joint ranges plus ``samples`` seeded draws inside the central
``inner`` fraction of every range (infinite ranges are taken as [-pi, pi]); the best one wins.
Self-collision is not checked: pass ``home=`` to :func:`robots.load` for a posture you trust.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["compute_home", "sigma_min"]


def sigma_min(model: Any, data: Any, q: np.ndarray, frame_id: int) -> float:
    """Smallest singular value of the tool Jacobian at ``q`` (six rows, or the angular three when nv < 6)."""
    import pinocchio as pin

    J = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
    rows = J if model.nv >= 6 else J[3:]
    return float(np.linalg.svd(rows, compute_uv=False).min())


def compute_home(
    model: Any,
    frame_id: int,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    samples: int = 400,
    inner: float = 0.6,
    seed: int = 0,
) -> tuple[np.ndarray, float]:
    """The candidate posture [rad] with the largest ``sigma_min``, and that value.

    Args:
        model: ``pinocchio.Model`` (one-dof joints, ``nq == nv``).
        frame_id: index of the tool frame.
        lower, upper: joint position limits [rad], ``(nq,)``.
        samples: number of seeded random candidates besides the range middle.
        inner: fraction of each range the candidates are drawn from, centred (0 < inner <= 1).
        seed: seed of the candidates (the result is reproducible).
    """
    lo = np.where(np.isfinite(lower), lower, -np.pi)
    hi = np.where(np.isfinite(upper), upper, np.pi)
    mid, half = 0.5 * (lo + hi), 0.5 * inner * (hi - lo)
    rng = np.random.default_rng(seed)
    candidates = np.vstack([mid, mid + half * rng.uniform(-1.0, 1.0, (samples, len(mid)))])
    data = model.createData()
    scores = np.array([sigma_min(model, data, q, frame_id) for q in candidates])
    best = int(np.argmax(scores))
    return candidates[best], float(scores[best])

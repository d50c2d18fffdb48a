"""Online calibration of the wheel odometry's heading drift: the turn it adds per metre driven.

Wheels of unequal diameter turn a robot's dead-reckoned heading by a constant amount per metre driven
(Borenstein and Feng's UMBmark calls it the type-B error). Noise averages out over many steps; this does not.
Where the registration leaves the heading free (a view of bare floor: every normal vertical) the fused step
takes the odometry's heading, bias included, so the heading error grows with the distance driven, and with it
the position error. The calibration fits the drift by least squares from the registered steps that moved and
removes it from the odometry prior before the prior seeds, guards and is fused with the next registration.

Only the heading drift is removed; the odometry's distance scale error stays in the prior, for the
registration to correct along the path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Steps whose odometry moved the camera less than this (metres) do not inform the fit (in-place turns).
MIN_STEP_M = 0.1
#: A step whose registered heading differs from the odometry's by more than this (degrees) is left out.
MAX_HEADING_RESIDUAL_DEG = 3.0


def heading_difference(a: np.ndarray, b: np.ndarray) -> float:
    """The rotation about the world's vertical (radians) that takes pose ``a``'s orientation to ``b``'s."""
    delta = b[:3, :3] @ a[:3, :3].T
    return float(np.arctan2(delta[1, 0] - delta[0, 1], delta[0, 0] + delta[1, 1]))


def turn_about_vertical(pose: np.ndarray, angle: float) -> np.ndarray:
    """``pose`` turned by ``angle`` (radians) about the world's vertical through its own centre."""
    c, s = np.cos(angle), np.sin(angle)
    turned = np.asarray(pose, float).copy()
    turned[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ turned[:3, :3]
    return turned


@dataclass
class OdometryCalibration:
    """The least-squares estimate of the odometry's heading drift (radians per metre).

    ``observe`` takes each registered step beside the odometry's step from the same pose; ``correct`` removes
    the estimated drift from an odometry prior once ``min_distance_m`` of registered motion back the fit.
    """

    min_distance_m: float = 2.0
    _distance: float = 0.0
    _d2: float = 0.0
    _heading_d: float = 0.0

    @property
    def ready(self) -> bool:
        return self._distance >= self.min_distance_m

    @property
    def heading_drift_per_m(self) -> float:
        """How far the odometry turns the heading per metre beyond the true turn (radians per metre)."""
        return self._heading_d / self._d2 if self._d2 > 0 else 0.0

    def observe(self, last: np.ndarray, odometry_prior: np.ndarray, registered: np.ndarray) -> None:
        """One step from pose ``last``: where the raw odometry put it and where the registration did."""
        odometry_m = float(np.linalg.norm(odometry_prior[:3, 3] - last[:3, 3]))
        registered_m = float(np.linalg.norm(registered[:3, 3] - last[:3, 3]))
        if odometry_m < MIN_STEP_M:
            return
        residual = heading_difference(registered, odometry_prior)   # the odometry's excess turn
        if abs(residual) > np.radians(MAX_HEADING_RESIDUAL_DEG):
            return
        self._distance += registered_m
        self._d2 += odometry_m ** 2
        self._heading_d += residual * odometry_m

    def correct(self, last: np.ndarray, odometry_prior: np.ndarray) -> np.ndarray:
        """The odometry prior from pose ``last`` with the estimated heading drift removed."""
        if not self.ready:
            return odometry_prior
        odometry_m = float(np.linalg.norm(odometry_prior[:3, 3] - last[:3, 3]))
        return turn_about_vertical(odometry_prior, -self.heading_drift_per_m * odometry_m)

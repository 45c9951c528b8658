"""Non-learned baselines recover known rotations of analytic normal fields, and admit their blind spots."""
import math

import numpy as np
import pytest

from equitac_sdk.estimation.baselines import PrincipalAxisYawEstimator, RegistrationYawEstimator
from equitac_sdk.geometry.so2 import wrap_to_half_pi
from equitac_sdk.tactile import NormalMap


def field_from_height(h):
    gy, gx = np.gradient(h)
    n = np.stack([-gx, gy, np.ones_like(h)], -1)  # gy along +rows -> y up flips the sign
    return (n / np.linalg.norm(n, axis=-1, keepdims=True)).astype(np.float32)


def key_like(n=96, yaw=0.0):
    """An elongated blade with an asymmetric notch, rotated analytically by yaw (CCW, y up)."""
    r, c = np.mgrid[0:n, 0:n].astype(float)
    x, y = c - (n - 1) / 2, (n - 1) / 2 - r
    xr, yr = math.cos(yaw) * x + math.sin(yaw) * y, -math.sin(yaw) * x + math.cos(yaw) * y
    h = 3.0 * np.exp(-(xr / 25.0) ** 2 - (yr / 7.0) ** 2)
    h += 1.5 * np.exp(-((xr - 15) / 4.0) ** 2 - ((yr - 4) / 3.0) ** 2)
    return NormalMap(field_from_height(h), h > 0.05, 0.06)


def round_blob(n=96, yaw=0.0):
    r, c = np.mgrid[0:n, 0:n].astype(float)
    x, y = c - (n - 1) / 2, (n - 1) / 2 - r
    h = 3.0 * np.exp(-(x ** 2 + y ** 2) / 300.0)
    return NormalMap(field_from_height(h), h > 0.05, 0.06)


@pytest.mark.parametrize("yaw_deg", [-70, -20, 5, 35, 80])
def test_principal_axis_recovers_the_yaw_of_an_elongated_contact(yaw_deg):
    est = PrincipalAxisYawEstimator(key_like()).estimate(key_like(yaw=math.radians(yaw_deg)))
    err = math.degrees(float(wrap_to_half_pi(est.alpha_t_rad + math.radians(yaw_deg))))
    assert abs(err) < 2.0
    assert est.confidence > 0.5


def test_principal_axis_has_no_confidence_on_a_round_contact():
    est = PrincipalAxisYawEstimator(round_blob()).estimate(round_blob())
    assert est.confidence < 0.05


@pytest.mark.parametrize("yaw_deg", [-80, -33, 12, 61])
def test_registration_recovers_the_yaw(yaw_deg):
    est = RegistrationYawEstimator(key_like()).estimate(key_like(yaw=math.radians(yaw_deg)))
    err = math.degrees(float(wrap_to_half_pi(est.alpha_t_rad + math.radians(yaw_deg))))
    assert abs(err) < 2.0
    assert est.confidence > 0.8

"""A nadir-pointing satellite's retroreflector offset in its yaw-steering attitude."""
import numpy as np

from measurements.laser import ground_track_axes
from measurements.modifiers import ReflectorOffset
from models.constants import GM_EARTH, OMEGA_EARTH
from models.elements import kepler_to_cartesian


def _orbit(u_deg):
    """Sentinel-3A-like: 7,190 km, 98.65 deg, at argument of latitude u."""
    return kepler_to_cartesian([7.19e6, 0.0, np.radians(98.65), 0.4, 0.0, np.radians(u_deg)], GM_EARTH)


def test_the_yaw_steering_frame_is_orthonormal_and_turns_with_the_earth():
    """z to nadir, x on the local horizontal; x leaves the inertial velocity by the angle of the
    Earth's rotation under the track: about 3.9 deg at the equator of a 98.65 deg orbit at 7,190 km
    (atan(omega R cos i' / v) with the ground speed), nothing at the poles."""
    for u, want in ((0.0, 3.9), (90.0, 0.0)):
        x = _orbit(u)
        ex, ey, ez = (a[0] for a in ground_track_axes(x[:3], x[3:], OMEGA_EARTH))
        M = np.stack([ex, ey, ez])
        assert np.allclose(M @ M.T, np.eye(3), atol=1e-12)
        assert np.allclose(ez, -x[:3] / np.linalg.norm(x[:3]))
        v = x[3:] / np.linalg.norm(x[3:])
        yaw = np.degrees(np.arccos(np.clip(ex @ v, -1, 1)))
        assert abs(yaw - want) < 0.3, (u, yaw)


class _Pred:
    def __init__(self, r, v, u):
        n = r.shape[0]
        self.value = np.zeros(n)
        self.H = np.zeros((n, 6))
        self.info = {"stations": [(np.arange(n), None, {"r_bounce": r, "v_bounce": v, "u_down": u})]}


class _Ctx:
    class rotation:
        omega = OMEGA_EARTH


def test_the_offset_partials_are_the_line_of_sight_projections():
    """The range correction is linear in the body-frame offset: its partials (the columns the fit
    estimates the offset with) equal the finite differences, and a nadir offset shortens the range of
    a station below the satellite by its length."""
    xs = np.stack([_orbit(u) for u in (0.0, 30.0, 75.0)])
    r, v = xs[:, :3], xs[:, 3:]
    station = r * (6.378e6 / np.linalg.norm(r, axis=1, keepdims=True)) + np.array([3e5, -2e5, 1e5])
    u = (r - station) / np.linalg.norm(r - station, axis=1, keepdims=True)
    b = np.array([0.3, -0.4, 0.8])
    mod = ReflectorOffset(b, estimated=True)
    pred = _Pred(r, v, u)
    cols = mod.apply(_Ctx, np.arange(3), pred, np.arange(3))
    base = pred.value.copy()
    for k, (rows, p, d) in enumerate(cols):
        step = np.zeros(3)
        step[k] = 1e-3
        other = _Pred(r, v, u)
        ReflectorOffset(b + step).apply(_Ctx, np.arange(3), other, np.arange(3))
        assert np.allclose((other.value - base) / 1e-3, d, atol=1e-9)
    below = _Pred(r[:1], v[:1], r[:1] / np.linalg.norm(r[:1]))         # the station straight below
    ReflectorOffset((0.0, 0.0, 0.8)).apply(_Ctx, np.arange(1), below, np.arange(1))
    assert abs(below.value[0] + 0.8) < 1e-12

"""imualign: the rotation between an optical marker cluster and an IMU, the gyro bias and the clock offset.

Quaternions are Hamilton, scalar first [w, x, y, z]; q_a_b maps frame b into frame a.
Gyro model: omega_imu = R(q_marker_imu)^T omega_marker + gyro_bias; t_optical = t_imu + time_offset_s.
"""

from typing import Any, Optional, Sequence

import numpy as np
import numpy.typing as npt

__version__: str

class InputError(ValueError):
    """Bad input data: file (the file or the arrays' names), row and column (1-based; 0 = not applicable), expected."""

    file: str
    row: int
    column: int
    expected: str

class ConventionError(ValueError):
    """The data look read with the wrong convention (units, quaternion order or direction); the message names the fix."""

class OptionsError(ValueError):
    """An invalid option or keyword argument."""

class Result:
    """A calibration's result; to_dict() is exactly the command line's JSON (without the files' provenance)."""

    @property
    def q_marker_imu(self) -> npt.NDArray[np.float64]:
        """q_marker_imu [w, x, y, z]: v_marker = q v_imu q*."""
    @property
    def q_imu_marker(self) -> npt.NDArray[np.float64]:
        """q_imu_marker [w, x, y, z] (the paper's q_MI)."""
    @property
    def gyro_bias_rad_s(self) -> npt.NDArray[np.float64]:
        """Gyro bias (rad/s, IMU frame)."""
    @property
    def time_offset_s(self) -> float:
        """t_optical = t_imu + time_offset_s, at clock_reference_time_s."""
    @property
    def rotation_std_deg(self) -> npt.NDArray[np.float64]:
        """1-sigma about the marker axes (deg)."""
    @property
    def gyro_bias_std_rad_s(self) -> npt.NDArray[np.float64]:
        """1-sigma of the bias (rad/s)."""
    @property
    def time_offset_std_s(self) -> float:
        """1-sigma (s)."""
    @property
    def clock_drift_ppm(self) -> float:
        """The IMU clock's loss on the optical clock (ppm)."""
    @property
    def clock_drift_std_ppm(self) -> float:
        """1-sigma (ppm)."""
    @property
    def clock_reference_time_s(self) -> float:
        """Optical time at which time_offset_s holds."""
    @property
    def covariance(self) -> npt.NDArray[np.float64]:
        """8 x 8: [rotation (rad, left increments about the marker axes), bias, offset (s), drift]."""
    @property
    def usable(self) -> bool:
        """True only when the truth lies within the reported sigma as far as the data can tell."""
    @property
    def status(self) -> str:
        """converged, degenerate_motion, poorly_determined, ..."""
    @property
    def message(self) -> str:
        """Why a result is not usable."""
    @property
    def warnings(self) -> list[str]:
        """Warnings, for people."""
    def summary(self) -> str:
        """The command line's summary lines."""
    def to_json(self) -> str:
        """The JSON text, as `imualign calibrate --out` writes it."""
    def to_dict(self) -> dict[str, Any]:
        """The JSON as a dict: exactly the keys of `imualign calibrate --out`."""

def calibrate(
    t_imu: npt.ArrayLike,
    gyr: npt.ArrayLike,
    t_optical: npt.ArrayLike,
    q_world_marker: Optional[npt.ArrayLike] = None,
    *,
    markers: Optional[npt.ArrayLike] = None,
    marker_labels: Optional[Sequence[str]] = None,
    acc: Optional[npt.ArrayLike] = None,
    mag: Optional[npt.ArrayLike] = None,
    origin_world_m: Optional[npt.ArrayLike] = None,
    **options: Any,
) -> Result:
    """Calibrates from arrays: t_imu (N,) s, gyr (N, 3) rad/s, t_optical (M,) s, and q_world_marker (M, 4)
    scalar first [w, x, y, z] or markers (M, K, 3) m. Options are calibrate's flags without the dashes, with
    the same defaults. The GIL is released while it runs."""

class Evaluation:
    """An orientation estimate judged against the optical reference; to_dict() is `imualign evaluate --summary`'s JSON."""

    @property
    def ok(self) -> bool:
        """Some estimate sample had a reference."""
    @property
    def message(self) -> str:
        """Why not, when not ok."""
    @property
    def time_s(self) -> npt.NDArray[np.float64]:
        """IMU clock (s)."""
    @property
    def total_deg(self) -> npt.NDArray[np.float64]:
        """Total error (deg), NaN where there is no reference."""
    @property
    def heading_deg(self) -> npt.NDArray[np.float64]:
        """Heading error (deg)."""
    @property
    def inclination_deg(self) -> npt.NDArray[np.float64]:
        """Inclination error (deg)."""
    def to_json(self) -> str:
        """The summary JSON text."""
    def to_dict(self) -> dict[str, Any]:
        """The summary as a dict: the keys of `imualign evaluate --summary`."""

def evaluate(
    t_estimate: npt.ArrayLike,
    q_earth_imu: npt.ArrayLike,
    t_optical: npt.ArrayLike,
    q_world_marker: npt.ArrayLike,
    calibration: Optional[Result] = None,
    *,
    movement: Optional[npt.ArrayLike] = None,
    remove_heading_offset: bool = False,
    q_earth_world: Optional[npt.ArrayLike] = None,
) -> Evaluation:
    """Judges a fusion's q_earth_imu (N, 4) [w, x, y, z] on the IMU clock against the optical q_world_marker
    (M, 4) [w, x, y, z] through a calibrate() Result (None: the identity alignment), with BROAD's metrics."""

class StreamingCalibrator:
    """A live estimate while recording, with the clock offset known: add samples as they arrive (either stream
    may run ahead), ask estimate() at any moment (microseconds)."""

    def __init__(
        self,
        *,
        time_offset_s: float = 0.0,
        window_s: float = 0.1,
        max_gap_s: float = 0.05,
        max_latency_s: float = 10.0,
        min_windows: int = 20,
    ) -> None: ...
    def add_gyro(self, t_imu: npt.ArrayLike, omega_imu_rad_s: npt.ArrayLike) -> None:
        """One sample (a float and 3 rates, rad/s, IMU axes) or many ((N,), (N, 3))."""
    def add_orientation(self, t_optical: npt.ArrayLike, q_world_marker: npt.ArrayLike) -> None:
        """One frame (a float and [w, x, y, z]) or many ((M,), (M, 4))."""
    def estimate(self) -> dict[str, Any]:
        """ok, message, q_marker_imu [w, x, y, z], gyro_bias_rad_s, rotation_std_deg, gyro_bias_std_rad_s,
        weakest_axis_marker, weakest_axis_std_deg, residual_rms_rad_s, windows, windows_dropped."""

def load(path: str, stream: str = "imu", **file_options: Any) -> dict[str, Any]:
    """Reads any file the command line reads; stream 'imu' or 'optical'. Quaternions [w, x, y, z]."""

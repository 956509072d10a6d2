"""Calibrate the bundled BROAD trial from Python, then judge a Madgwick filter's orientation against
the optical reference, as `imualign calibrate` and `imualign evaluate` do on the command line.

    python3 examples/python/calibrate_and_evaluate.py

Quaternions are scalar first [w, x, y, z] throughout; q_a_b maps frame b into frame a.
"""

import os
import subprocess
import tempfile

import numpy as np

import imualign

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
TRIAL = os.path.join(ROOT, "examples", "broad", "07_undisturbed_fast_rotation_B.hdf5")

# 1. Load both streams (any format the command line reads) as NumPy arrays.
imu = imualign.load(TRIAL)                # t_imu (N,), gyr (N, 3) rad/s, acc, mag
optical = imualign.load(TRIAL, "optical")  # t_optical (M,), q_world_marker (M, 4) [w, x, y, z], origin_world_m
print(imu["description"])
print(optical["description"])

# 2. Calibrate: q_marker_imu, gyro bias, clock offset and drift, q_earth_world, each with its 1-sigma.
result = imualign.calibrate(imu["t_imu"], imu["gyr"], optical["t_optical"], optical["q_world_marker"],
                            acc=imu["acc"], mag=imu["mag"], origin_world_m=optical["origin_world_m"])
print(result.summary())
if not result.usable:
    raise SystemExit("not usable: " + result.message)
d = result.to_dict()  # exactly the keys of `imualign calibrate --out`
print("q_marker_imu [w x y z]", np.round(result.q_marker_imu, 6), "1-sigma (deg)", np.round(result.rotation_std_deg, 4))
print("q_earth_world [w x y z]", d["q_earth_world"], "heading from", d["heading_source"])

# 3. An orientation estimate to judge: here Madgwick's filter from the helper tool (your own fusion's
#    q_earth_imu on the IMU clock goes here instead).
madgwick = os.path.join(ROOT, "build", "imualign-madgwick")
with tempfile.TemporaryDirectory() as tmp:
    fusion_csv = os.path.join(tmp, "fusion.csv")
    subprocess.run([madgwick, "--imu", TRIAL, "--beta", "0.12", "--out", fusion_csv], check=True)
    estimate = imualign.load(fusion_csv, "optical", format="csv")  # time,qw,qx,qy,qz

# 4. Evaluate with BROAD's metrics, the calibration's uncertainty propagated into each RMSE.
for label, calibration in (("our calibration", result), ("identity (BROAD's own alignment)", None)):
    e = imualign.evaluate(estimate["t_optical"], estimate["q_world_marker"], optical["t_optical"],
                          optical["q_world_marker"], calibration, movement=optical["movement"])
    m = e.to_dict()["movement"]
    print("%-34s RMSE total %.3f ± %.3f deg, heading %.3f, inclination %.3f (movement phase, %d samples)" % (
        label, m["total_rmse_deg"], m["total_rmse_std_deg"], m["heading_rmse_deg"], m["inclination_rmse_deg"],
        m["samples"]))
    # The error time series, NaN where there is no reference (optical gaps):
    worst = np.nanmax(e.total_deg)
    print("%-34s worst total error %.2f deg at t = %.2f s" % ("", worst, e.time_s[np.nanargmax(e.total_deg)]))

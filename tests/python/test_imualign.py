"""The Python module against the command line: the same files give the same JSON; bad arrays raise
clear errors; the GIL is released; a batch in threads gives the same results; every public name has
a docstring and a stub. Run through ctest (tests/CMakeLists.txt sets PYTHONPATH and IMUALIGN_CLI)."""

import ast
import concurrent.futures
import json
import os
import subprocess
import tempfile
import threading
import time

import numpy as np
import pytest

import imualign

SOURCE = os.environ.get("IMUALIGN_SOURCE", os.path.join(os.path.dirname(__file__), "..", ".."))
CLI = os.environ.get("IMUALIGN_CLI", os.path.join(SOURCE, "build", "imualign"))
SHARED = os.environ.get("IMUALIGN_SHARED_DATA", os.path.join(SOURCE, "..", "shared", "data"))
SIMULATED = os.path.join(SOURCE, "examples", "simulated")
BROAD_EXAMPLE = os.path.join(SOURCE, "examples", "broad", "07_undisturbed_fast_rotation_B.hdf5")
BROAD = os.path.join(SHARED, "datasets", "broad")


def cli_json(imu, optical, *flags):
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "r.json")
        subprocess.run([CLI, "calibrate", "--imu", imu, "--optical", optical, "--out", out, "--quiet", *flags],
                       check=False, capture_output=True)
        with open(out) as f:
            return json.load(f)


def without_provenance(d):
    d = dict(d)
    d.pop("provenance", None)
    return d


def calibrate_files(imu_path, optical_path, **options):
    imu = imualign.load(imu_path)
    opt = imualign.load(optical_path, "optical", **{k: v for k, v in options.items() if k in ("quat_order",)})
    if "markers" in opt:
        return imualign.calibrate(imu["t_imu"], imu["gyr"], opt["t_optical"], markers=opt["markers"],
                                  marker_labels=opt["marker_labels"], acc=imu["acc"], mag=imu["mag"], **options)
    return imualign.calibrate(imu["t_imu"], imu["gyr"], opt["t_optical"], opt["q_world_marker"], acc=imu["acc"],
                              mag=imu["mag"], origin_world_m=opt.get("origin_world_m"), **options)


@pytest.mark.parametrize("imu,optical", [
    (os.path.join(SIMULATED, "imu.csv"), os.path.join(SIMULATED, "optical.csv")),
    (BROAD_EXAMPLE, BROAD_EXAMPLE),
])
def test_the_result_is_the_command_lines_json(imu, optical):
    py = calibrate_files(imu, optical)
    cli = cli_json(imu, optical)
    assert without_provenance(py.to_dict()) == without_provenance(cli)
    assert py.usable and py.status == "converged"
    # Attributes are the JSON's values; quaternions scalar first.
    assert np.array_equal(py.q_marker_imu, np.array(cli["q_marker_imu"]))
    assert py.q_marker_imu[0] >= 0.0 and abs(np.linalg.norm(py.q_marker_imu) - 1.0) < 1e-12
    assert np.array_equal(py.rotation_std_deg, np.array(cli["rotation_std_deg"]))
    assert py.time_offset_s == cli["time_offset_s"]
    assert py.covariance.shape == (8, 8)


def test_options_are_the_command_lines():
    imu = os.path.join(SIMULATED, "imu.csv")
    opt = os.path.join(SIMULATED, "optical.csv")
    py = calibrate_files(imu, opt, method="paper", time_offset_s=0.0, clock_drift="off")
    cli = cli_json(imu, opt, "--method", "paper", "--time-offset-s", "0", "--clock-drift", "off")
    # The command line also warns of its flags that a method ignores; the rest is the same.
    cli["warnings"] = [w for w in cli["warnings"] if not w.startswith("--")]
    assert without_provenance(py.to_dict()) == without_provenance(cli)
    assert py.to_dict()["method"] == "paper"


def test_truth_is_recovered_from_arrays():
    imu = imualign.load(os.path.join(SIMULATED, "imu.csv"))
    opt = imualign.load(os.path.join(SIMULATED, "optical.csv"), "optical")
    with open(os.path.join(SIMULATED, "truth.json")) as f:
        truth = json.load(f)
    r = imualign.calibrate(imu["t_imu"], imu["gyr"], opt["t_optical"], markers=opt["markers"])
    dot = abs(float(np.dot(r.q_marker_imu, np.array(truth["q_marker_imu"]))))
    angle_deg = 2.0 * np.degrees(np.arccos(min(1.0, dot)))
    assert angle_deg < 4.0 * max(r.rotation_std_deg)


def test_bad_arrays_raise_clear_errors():
    imu = imualign.load(os.path.join(SIMULATED, "imu.csv"))
    opt = imualign.load(os.path.join(SIMULATED, "optical.csv"), "optical")
    t, g, to, m = imu["t_imu"], imu["gyr"], opt["t_optical"], opt["markers"]
    with pytest.raises(ValueError, match=r"gyr: expected shape \(%d, 3\)" % len(t)):
        imualign.calibrate(t, g[:, :2], to, markers=m)
    with pytest.raises(ValueError, match=r"markers: expected shape"):
        imualign.calibrate(t, g, to, markers=m[:, :2, :])
    with pytest.raises(ValueError, match="either q_world_marker"):
        imualign.calibrate(t, g, to)
    bad = t.copy()
    bad[100] = bad[99]
    with pytest.raises(imualign.InputError, match="sample 101: time is not strictly increasing") as e:
        imualign.calibrate(bad, g, to, markers=m)
    assert e.value.file == "t_imu/gyr"
    bad = t.copy()
    bad[5] = np.nan
    with pytest.raises(imualign.InputError, match="sample 6"):
        imualign.calibrate(bad, g, to, markers=m)
    with pytest.raises(imualign.OptionsError, match="clock_drift"):
        imualign.calibrate(t, g, to, markers=m, clock_drift="maybe")
    with pytest.raises(imualign.OptionsError, match="unknown option 'no_such_option'"):
        imualign.calibrate(t, g, to, markers=m, no_such_option=1)
    with pytest.raises(ValueError, match="expected an array of numbers"):
        imualign.calibrate(["a", "b"], g, to, markers=m)


def test_file_errors_name_the_file_row_and_column():
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "bad.csv")
        with open(path, "w") as f:
            f.write("time,gyr_x,gyr_y,gyr_z\n0,0,0,0\n0.01,0,x,0\n")
        with pytest.raises(imualign.InputError) as e:
            imualign.load(path)
        assert e.value.file == path
        assert e.value.row == 3
        assert e.value.column == 3
        assert "bad.csv" in str(e.value)


def test_the_gil_is_released_while_calibrating():
    imu = imualign.load(BROAD_EXAMPLE)
    opt = imualign.load(BROAD_EXAMPLE, "optical")
    done = threading.Event()
    result = []

    def work():
        result.append(imualign.calibrate(imu["t_imu"], imu["gyr"], opt["t_optical"], opt["q_world_marker"], threads=1))
        done.set()

    thread = threading.Thread(target=work)
    start = time.perf_counter()
    last, longest = start, 0.0
    thread.start()
    while not done.is_set():
        now = time.perf_counter()
        longest = max(longest, now - last)
        last = now
    thread.join()
    took = time.perf_counter() - start
    assert result[0].usable
    # With the GIL held through the calibration, this loop would stall for all of it.
    assert took > 0.1, took
    assert longest < 0.5 * took, (longest, took)


def broad_trials():
    if not os.path.isdir(BROAD):
        if os.environ.get("IMUALIGN_REQUIRE_DATA") == "1":
            pytest.fail("no %s: CI always has ../shared/data" % BROAD)
        pytest.skip("no %s (../shared/data is not here)" % BROAD)
    return sorted(os.path.join(BROAD, f) for f in os.listdir(BROAD) if f.endswith(".hdf5"))


def test_a_batch_in_threads_gives_the_same_results():
    paths = broad_trials()
    assert len(paths) >= 3
    data = [(imualign.load(p), imualign.load(p, "optical")) for p in paths]

    def run(pair):
        imu, opt = pair
        return imualign.calibrate(imu["t_imu"], imu["gyr"], opt["t_optical"], opt["q_world_marker"], acc=imu["acc"],
                                  mag=imu["mag"], threads=1).to_dict()

    one_by_one = [run(p) for p in data]
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        in_threads = list(pool.map(run, data))
    assert [without_provenance(d) for d in in_threads] == [without_provenance(d) for d in one_by_one]


def test_every_public_name_has_a_docstring_and_a_stub():
    stub_path = os.path.join(os.path.dirname(imualign.__file__), "imualign.pyi")
    with open(stub_path) as f:
        tree = ast.parse(f.read())
    stubbed = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    stubbed |= {n.target.id for n in tree.body if isinstance(n, ast.AnnAssign) and not n.target.id.startswith("_")}
    assert isinstance(imualign.__version__, str)
    public = {n for n in dir(imualign) if not n.startswith("_")}
    assert public == stubbed, (public ^ stubbed)
    for name in public:
        assert getattr(imualign, name).__doc__, name
    result_stub = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Result")
    result_names = {n.name for n in result_stub.body if isinstance(n, ast.FunctionDef)}
    public_result = {n for n in dir(imualign.Result) if not n.startswith("_")}
    assert public_result == result_names, (public_result ^ result_names)
    for name in public_result:
        assert getattr(imualign.Result, name).__doc__, name
    assert "[w, x, y, z]" in imualign.calibrate.__doc__
    assert "[w, x, y, z]" in imualign.load.__doc__


def madgwick_csv(directory):
    madgwick = os.path.join(os.path.dirname(CLI), "imualign-madgwick")
    out = os.path.join(directory, "fusion.csv")
    subprocess.run([madgwick, "--imu", BROAD_EXAMPLE, "--beta", "0.12", "--out", out], check=True, capture_output=True)
    return out


def test_evaluate_is_the_command_lines():
    with tempfile.TemporaryDirectory() as d:
        fusion = madgwick_csv(d)
        cal_path = os.path.join(d, "cal.json")
        summary = os.path.join(d, "summary.json")
        subprocess.run([CLI, "calibrate", "--imu", BROAD_EXAMPLE, "--optical", BROAD_EXAMPLE, "--out", cal_path,
                        "--quiet"], check=True, capture_output=True)
        est = imualign.load(fusion, "optical", format="csv")
        opt = imualign.load(BROAD_EXAMPLE, "optical")
        imu = imualign.load(BROAD_EXAMPLE)
        cal = imualign.calibrate(imu["t_imu"], imu["gyr"], opt["t_optical"], opt["q_world_marker"], acc=imu["acc"],
                                 mag=imu["mag"], origin_world_m=opt["origin_world_m"])
        for calibration, flag in ((None, "identity"), (cal, cal_path)):
            subprocess.run([CLI, "evaluate", "--estimate", fusion, "--optical", BROAD_EXAMPLE, "--calibration", flag,
                            "--summary", summary, "--quiet"], check=True, capture_output=True)
            with open(summary) as f:
                cli = json.load(f)
            ev = imualign.evaluate(est["t_optical"], est["q_world_marker"], opt["t_optical"], opt["q_world_marker"],
                                   calibration, movement=opt["movement"])
            py = ev.to_dict()
            for k in ("movement", "all"):
                if calibration is None:
                    assert py[k] == cli[k], (flag, k)
                else:  # the command line's calibration went through its JSON file: the last digit may differ
                    assert py[k].keys() == cli[k].keys()
                    for key, value in py[k].items():
                        assert value == pytest.approx(cli[k][key], rel=1e-12), (k, key)
            assert ev.ok and len(ev.total_deg) == len(est["t_optical"])
            rmse = np.sqrt(np.nanmean(ev.total_deg[~np.isnan(ev.total_deg)] ** 2))
            assert abs(rmse - py["all"]["total_rmse_deg"]) < 1e-9
        # BROAD's published Madgwick figure for trial 07 at beta 0.12 (identity alignment).
        ident = imualign.evaluate(est["t_optical"], est["q_world_marker"], opt["t_optical"], opt["q_world_marker"],
                                  movement=opt["movement"]).to_dict()
        assert abs(ident["movement"]["total_rmse_deg"] - 4.996) < 0.02
        uncal = imualign.calibrate(imu["t_imu"][:3000], imu["gyr"][:3000] * 0.0, opt["t_optical"][:3000],
                                   opt["q_world_marker"][:3000])
        assert not uncal.usable
        with pytest.raises(imualign.OptionsError, match="not usable"):
            imualign.evaluate(est["t_optical"], est["q_world_marker"], opt["t_optical"], opt["q_world_marker"], uncal)


def test_the_streaming_estimate_agrees_with_the_batch():
    imu = imualign.load(BROAD_EXAMPLE)
    opt = imualign.load(BROAD_EXAMPLE, "optical")
    batch = imualign.calibrate(imu["t_imu"], imu["gyr"], opt["t_optical"], opt["q_world_marker"])
    live = imualign.StreamingCalibrator(time_offset_s=batch.time_offset_s)
    assert not live.estimate()["ok"]
    # In pieces, as they would arrive, the optical stream running ahead.
    for k in range(0, len(imu["t_imu"]), 5000):
        live.add_orientation(opt["t_optical"][k:k + 5000], opt["q_world_marker"][k:k + 5000])
        live.add_gyro(imu["t_imu"][k:k + 5000], imu["gyr"][k:k + 5000])
    e = live.estimate()
    assert e["ok"], e["message"]
    dot = abs(float(np.dot(e["q_marker_imu"], batch.q_marker_imu)))
    angle_deg = 2.0 * np.degrees(np.arccos(min(1.0, dot)))
    assert angle_deg < 3.0 * max(e["rotation_std_deg"]), (angle_deg, e["rotation_std_deg"])
    assert e["windows"] > 500
    with pytest.raises(imualign.InputError, match="gyro stream"):
        live.add_gyro(0.0, [0.0, 0.0, 0.0])
    with pytest.raises(imualign.OptionsError):
        imualign.StreamingCalibrator(window_s=-1.0)


def test_options_and_text_are_checked_and_never_crash():
    imu = imualign.load(os.path.join(SIMULATED, "imu.csv"))
    opt = imualign.load(os.path.join(SIMULATED, "optical.csv"), "optical")
    t, g, to, m = imu["t_imu"], imu["gyr"], opt["t_optical"], opt["markers"]
    base = imualign.calibrate(t, g, to, markers=m, method="paper")
    # gyro_unit describes the array given.
    deg = imualign.calibrate(t, np.degrees(g), to, markers=m, method="paper", gyro_unit="deg/s")
    assert np.array_equal(deg.q_marker_imu, base.q_marker_imu) or np.allclose(deg.q_marker_imu, base.q_marker_imu, atol=1e-12)
    # NumPy scalars are numbers; NaN, inf and wrong types are OptionsErrors naming the option.
    same = imualign.calibrate(t, g, to, markers=m, method="paper", threads=np.int64(1))
    assert np.array_equal(same.q_marker_imu, base.q_marker_imu)
    for bad in (dict(time_offset_s=float("nan")), dict(time_offset_s=float("inf")), dict(threads=2 ** 40),
                dict(threads=1.5), dict(acc_bias_prior_mg=-10.0), dict(method=object())):
        with pytest.raises(imualign.OptionsError, match=list(bad)[0]):
            imualign.calibrate(t, g, to, markers=m, **bad)
    with pytest.raises(TypeError, match="marker_labels"):
        imualign.calibrate(t, g, to, markers=m, marker_labels=[1, 2, 3, 4])
    with pytest.raises(TypeError, match="calibration"):
        imualign.evaluate(to, np.tile([1.0, 0, 0, 0], (len(to), 1)), to, np.tile([1.0, 0, 0, 0], (len(to), 1)), {})
    # A file with bytes that are not UTF-8: an InputError with its place, never a UnicodeDecodeError.
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "latin1.csv")
        with open(path, "wb") as f:
            f.write(b"time,gyr_x,gyr_y,gyr_z\n0,0,0,0\n0.01,\xe9\xff,0,0\n")
        with pytest.raises(imualign.InputError) as e:
            imualign.load(path)
        assert e.value.row == 3 and e.value.column == 2
        import pathlib
        assert imualign.load(pathlib.Path(os.path.join(SIMULATED, "imu.csv")))["gyr"].shape == g.shape

"""pytest suite of the Python module: each function against the CLI's JSON/CSV on the fixtures
(the same C++ path: equal to the last bit) and against numpy/scipy or closed forms.

Environment (set by tests/CMakeLists.txt): PYTHONPATH (the built module), LAYERSCOPE (the CLI),
FIXTURES, DOCS (docs/).
"""
import json
import os
import re
import subprocess

import numpy as np
import pytest
from scipy import stats

import layerscope as ls

FIX = os.environ["FIXTURES"]
SET = f"{FIX}/maps/ti64_set.h5"
TIF = f"{FIX}/maps/ti64_layer_1.tif"


def cli(*args):
    out = subprocess.run([os.environ["LAYERSCOPE"], *args], check=True, capture_output=True, text=True)
    return out.stdout


def test_read_map_views_the_file_data_without_copies():
    m = ls.read_map(f"{SET}:layer_1")
    assert m.shape == (128, 800) and m.pixel_size_um == 15.5
    assert m.depth_um.dtype == np.float32 and m.depth_um.flags["C_CONTIGUOUS"]
    assert not m.depth_um.flags["OWNDATA"]  # a view of the map
    import h5py
    ref = h5py.File(SET)["layers/layer_1"]
    assert np.array_equal(m.depth_um, ref["depth"][()])
    assert np.array_equal(m.uncertainty_um, ref["uncertainty"][()])
    assert m.attributes["nominal_thickness_um"] == 100.0
    assert m.attributes["material"] == "Ti-6Al-4V"
    assert len(ls.read_maps(SET)) == 3
    view = ls.read_map(f"{SET}:layer_2").depth_um  # the view keeps its map alive
    import gc
    gc.collect()
    assert np.array_equal(view, h5py.File(SET)["layers/layer_2"]["depth"][()])


def test_metrics_equal_the_cli_json_to_the_last_bit():
    j = json.loads(cli("metrics", "--json", SET))
    for k, layer in enumerate(["layer_1", "layer_2", "layer_3"]):
        py = ls.metrics(ls.read_map(f"{SET}:{layer}"))
        ref = j["layers"][k]
        for key in ["mean_um", "variance_um2", "skewness_g1", "coverage", "packing_fraction",
                    "median_uncertainty_um", "mean_statistical_um", "min_um", "max_um"]:
            assert py[key] == ref[key], (layer, key)


def test_metrics_against_numpy_and_scipy():
    m = ls.read_map(f"{SET}:layer_3")
    d = m.depth_um[m.valid == 1].astype(np.float64)
    r = ls.metrics(m)
    assert abs(r["mean_um"] - d.mean()) < 1e-9 * d.mean()
    assert abs(r["variance_um2"] - d.var()) < 1e-9 * d.var()
    assert abs(r["skewness_g1"] - stats.skew(d)) < 1e-9


def test_psd_radial_sum_is_the_variance_and_matches_the_cli():
    m = ls.read_map(f"{SET}:layer_1")
    p = ls.psd(m)
    rad = p["radial"]
    total = np.nansum(rad["variance_um2"]) + rad["below_variance_um2"] + rad["beyond_variance_um2"]
    assert abs(total - p["variance_um2"]) < 1e-9 * p["variance_um2"]  # Parseval
    d = m.depth_um.astype(np.float64)
    assert abs(p["variance_um2"] - d.var()) < 1e-6 * d.var()
    rows = [l for l in cli("psd", f"{SET}:layer_1").splitlines() if l and not l.startswith("#")]
    head = rows[0].split(",")
    band = [dict(zip(head, r.split(","))) for r in rows[1:]]
    band = [b for b in band if b["region"] == "radial" and b["bin"] == "band"]
    assert len(band) == len(rad["density_um2_mm"])
    for b, v in zip(band, rad["density_um2_mm"]):
        if b["density_um2_mm"] not in ("", "nan"):
            assert float(b["density_um2_mm"]) == v


def test_washboard_predict_closed_form():
    w = ls.washboard_predict(traverse_mm_s=50, rpm=250, runout_um=15, packing_fraction=0.5)
    text = json.dumps(w)
    period = float(re.search(r'"period_mm": ([0-9.e+-]+)', text).group(1))
    assert abs(period - 50 / (250 / 60)) < 1e-12  # lambda = v / (rpm / 60)


def test_washboard_find_equals_the_cli():
    ref = json.loads(cli("washboard", "--map", f"{SET}:layer_1", "--json"))
    pred = ref["prediction"]["input"]
    d = ls.washboard_find(ls.read_map(f"{SET}:layer_1"), traverse_mm_s=pred["traverse_mm_s"],
                          rpm=pred["rpm"], runout_um=pred["runout_um"],
                          packing_fraction=pred["packing_fraction"])
    for key in ["band_variance_um2", "band_cells", "predicted_variance_um2",
                "ratio_measured_to_predicted", "implied_runout_um"]:
        assert d[key] == ref["detection"][key], key


def test_cdf_band_matches_numpy():
    maps = ls.read_maps(SET)
    b = ls.cdf_band(maps)
    t = b["t_um"]
    f = []
    for m in maps:
        d = np.sort(m.depth_um[m.valid == 1].astype(np.float64))
        f.append(np.searchsorted(d, t, side="right") / d.size)
    f = np.array(f)
    assert np.allclose(b["cdf_mean"], f.mean(axis=0), atol=1e-12)
    assert np.allclose(b["cdf_sd"], f.std(axis=0, ddof=1), atol=1e-12)


def test_depth_from_one_sphere_is_its_volume():
    r = 20e-6
    m = ls.depth_from_particles(np.array([100e-6]), np.array([100e-6]), np.array([r]),
                                np.array([r]), x0_m=0, y0_m=0, length_x_m=200e-6,
                                length_y_m=200e-6, pixel_m=10e-6, subsample=16)
    volume_um3 = m.depth_um.astype(np.float64).sum() * m.pixel_size_um ** 2
    exact = 4 / 3 * np.pi * (r * 1e6) ** 3
    assert abs(volume_um3 - exact) < 2e-3 * exact


def test_write_read_round_trip(tmp_path):
    m = ls.LayerMap(np.arange(20, dtype=np.float32).reshape(4, 5) + 1, 15.5, name="a")
    ls.write_map(str(tmp_path / "a.h5"), m)
    back = ls.read_map(str(tmp_path / "a.h5"))
    assert np.array_equal(back.depth_um, m.depth_um) and back.name == "a"
    with pytest.raises(ls.OutputError):
        ls.write_map(str(tmp_path / "a.h5"), m)
    ls.write_map(str(tmp_path / "a.tif"), m)
    assert np.array_equal(ls.read_map(str(tmp_path / "a.tif")).depth_um, m.depth_um)


def test_errors_follow_the_exit_codes():
    with pytest.raises(ls.InputError) as e:
        ls.read_map("/nonexistent.h5")
    assert "nonexistent.h5" in str(e.value) and ls.InputError.exit_code == 3
    assert issubclass(ls.ConfigError, ls.Error) and ls.ConfigError.exit_code == 4
    with pytest.raises(ls.ConfigError):
        ls.washboard_predict(traverse_mm_s=50, rpm=0, runout_um=15, packing_fraction=0.5)


def test_bad_arrays_raise_type_error_not_crash():
    with pytest.raises(TypeError, match="float32"):
        ls.LayerMap(np.zeros((4, 4)), 15.5)  # float64
    with pytest.raises(TypeError, match="C-contiguous"):
        ls.LayerMap(np.zeros((8, 8), dtype=np.float32)[:, ::2], 15.5)
    with pytest.raises(TypeError):
        ls.LayerMap(np.zeros(16, dtype=np.float32), 15.5)  # rank 1
    with pytest.raises(TypeError):
        ls.depth_from_particles(np.zeros(3, dtype=np.float32), np.zeros(3), np.zeros(3),
                                np.zeros(3), 0, 0, 1e-3, 1e-3)


def test_invert_stacks_equals_the_cli(tmp_path):
    cfg = f"{FIX}/xray/ti64.toml"
    cli("xray", "simulate", "-c", cfg, "--truth", f"{SET}:layer_2", "-o", str(tmp_path))
    st = [str(tmp_path / f) for f in ("dark.tif", "baseline.tif", "sample.tif")]
    cli("xray", "invert", "-c", cfg, "--dark", st[0], "--baseline", st[1], "--sample", st[2],
        "-o", str(tmp_path / "l.h5"))
    m = ls.invert_stacks(cfg, [st[0]], [st[1]], [st[2]])
    ref = ls.read_map(str(tmp_path / "l.h5"))
    assert np.array_equal(m.depth_um, ref.depth_um)
    assert np.array_equal(m.uncertainty_um, ref.uncertainty_um)
    # The same from a dict of the TOML keys.
    d = {"powder": {"composition": {"Ti": 0.8975, "Al": 0.0625, "V": 0.04}, "density_g_cm3": 4.43}}
    m2 = ls.invert_stacks(d, [st[0]], [st[1]], [st[2]])
    assert np.array_equal(m2.depth_um, ref.depth_um)


def test_compare_picks_the_nearest_layer():
    exp = ls.read_maps(SET)
    sims = []
    for i, shift in enumerate([-10.0, 0.0, 10.0]):
        m = ls.read_map(f"{SET}:layer_1")
        s = ls.LayerMap(np.ascontiguousarray(m.depth_um + np.float32(shift)), 15.5, name=f"s{i}")
        sims.append(s)
    r = ls.compare(exp, sims, bootstrap=0)
    w1 = [l["w1_um"] for l in r["layers"]]
    assert np.argmin(w1) == 1
    assert abs(w1[0] - 10.0) < 1.0 and abs(w1[2] - 10.0) < 1.0  # a shift of 10 um: W1 ~ 10


def test_the_docs_example_runs_as_written():
    text = open(os.path.join(os.environ["DOCS"], "python.md")).read()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    code = code.replace("fixtures/", FIX + "/")
    exec(compile(code, "docs/python.md", "exec"), {})

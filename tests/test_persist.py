"""sj.save / sj.load: every model kind, a fit and a sweep's configuration back bit for bit, and
the files that must be refused (a user function, a truncated or edited file, an unknown class, a
pickle, a newer format). The file layout is checked from outside: a zip of one JSON structure
whose checksum is SHA-256 over its sorted, compact JSON, and .npy arrays."""

import hashlib
import io
import json
import zipfile

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import spherejax as sj

PROFILE = sj.PowerSurface(0.3, 0.1, 2.0)
GRID = sj.GridSurface(
    np.linspace(-2.0, 2.0, 6),
    np.linspace(-2.0, 2.0, 5),
    0.25 * np.add.outer(np.linspace(-2.0, 2.0, 6) ** 2, np.linspace(-2.0, 2.0, 5) ** 2),
)
MODELS = {
    "polar power drag": sj.RollingSphere(
        PROFILE, k=0.4, g=9.81, m=0.2, drag=sj.PowerSeriesDrag((0.01, 0.002))
    ),
    "polar power-sum marble": sj.RollingSphere(
        sj.PowerSumSurface([0.5, 0.1], [2.0, 4.0]), rolling="marble", mu_static=0.6
    ),
    "ball paraboloid": sj.RollingBall(sj.Paraboloid(1.0, 0.5), rolling_resistance=0.01),
    "ball revolution marble radius": sj.RollingBall(
        sj.Revolution(PROFILE), rolling="marble", radius=0.05
    ),
    "ball grid": sj.RollingBall(GRID, k=2 / 5),
    "ball rotating": sj.RollingBall(sj.Rotating(sj.Paraboloid(1.0, 1.0), 0.7), rolling="marble"),
}


def _bits(tree):
    leaves, treedef = jax.tree.flatten(tree)
    return treedef, [
        (np.asarray(x).dtype, np.asarray(x).shape, np.asarray(x).tobytes()) for x in leaves
    ]


def _same_bits(a, b):
    assert type(a) is type(b)
    assert _bits(a) == _bits(b)


@pytest.mark.parametrize("name", MODELS)
def test_every_model_kind_comes_back_bit_for_bit(name, tmp_path):
    """Same class, same static fields (the tree structure) and the same parameter bits: so the
    same compiled solve of the same numbers."""
    model = MODELS[name]
    back = sj.load(sj.save(model, tmp_path / "model.sjz"))
    _same_bits(model, back)
    assert back.state_names == model.state_names


def test_the_same_simulate_result_bit_for_bit(tmp_path):
    model = MODELS["polar power drag"]
    back = sj.load(sj.save(model, tmp_path / "model.sjz"))
    y0 = jnp.asarray([1.0, 0.0, 0.0, 1.0])
    first, second = (sj.simulate(m, y0, 0.5, num_points=5) for m in (model, back))
    assert np.asarray(first.ys).tobytes() == np.asarray(second.ys).tobytes()
    assert int(first.status) == int(second.status) == sj.Status.SUCCESS


def _height(x, y, p):
    return 0.5 * p[0] * x**2 + 0.5 * p[1] * y**2


def test_user_functions_are_refused_unless_saved_by_name(tmp_path):
    model = sj.RollingBall(sj.HeightField(_height, jnp.asarray([1.0, 0.5])))
    with pytest.raises(ValueError, match=r"surface\.fn holds the function _height"):
        sj.save(model, tmp_path / "f.sjz")
    assert not list(tmp_path.iterdir())  # nothing written, not even half a file
    path = sj.save(model, tmp_path / "f.sjz", functions="by_name")
    with pytest.raises(ValueError, match=r"needs its functions back.*'surface\.fn'"):
        sj.load(path)
    other = lambda x, y, p: x * y  # noqa: E731
    with pytest.raises(ValueError, match=r"the function given for surface\.fn is not the one"):
        sj.load(path, functions={"surface.fn": other})
    back = sj.load(path, functions={"surface.fn": _height})
    _same_bits(model, back)
    profile = sj.RollingSphere(sj.FunctionSurface(lambda r, c: c[0] * r**2, jnp.asarray([0.5])))
    with pytest.raises(ValueError, match=r"surface\.fn holds the function"):
        sj.save(profile, tmp_path / "g.sjz")


def _fake_fit():
    model = MODELS["polar power drag"]
    names = ["surface.a", "drag.coeffs[0]", "drag.coeffs[1]"]
    covariance = np.asarray([[4e-4, 1e-6, 0.0], [1e-6, 1e-6, 0.0], [0.0, 0.0, 1e-8]])
    return sj.fit.FitResult(
        model=model, y0=np.asarray([1.0, 0.0, 0.0, 1.0]),
        values={"surface.a": np.asarray(0.3), "drag.coeffs": np.asarray([0.01, 0.002])},
        loss=2.5e-4, history=[1.0, 1e-2, 2.5e-4, 2.5e-4], steps=4, converged=True,
        message="converged after 4 steps",
        stderr=dict(zip(names, np.sqrt(np.diag(covariance)), strict=True)),
        estimates=dict(zip(names, [0.3, 0.01, 0.002], strict=True)),
        fitted_positions=np.ones((3, 2)) / 3,
        covariance=covariance, noise=1e-3, num_residuals=6, degenerate=("g", "k"),
        verdict=sj.fit.FitVerdict.STATIONARY,
    )  # fmt: skip


def test_a_fit_comes_back_whole(tmp_path):
    fit = _fake_fit()
    back = sj.load(sj.save(fit, tmp_path / "fit.sjz"))
    _same_bits(fit.model, back.model)
    assert back.verdict is sj.fit.FitVerdict.STATIONARY and back.converged
    for name in ("loss", "history", "steps", "message", "noise", "num_residuals", "degenerate"):
        assert getattr(back, name) == getattr(fit, name), name
    assert back.estimates == fit.estimates and list(back.stderr) == list(fit.stderr)
    for name in ("y0", "covariance", "fitted_positions"):
        assert getattr(back, name).tobytes() == getattr(fit, name).tobytes(), name
    for key, value in fit.stderr.items():
        assert type(back.stderr[key]) is type(value) and back.stderr[key] == value


def test_a_sweep_configuration_comes_back_and_runs_as_given(tmp_path):
    y0s, params = sj.sweep_grid([1.0, 0.0, 0.0, 1.0], {"phidot": [0.9, 1.1], "surface.a": [0.3]})
    event = lambda t, y, model: y[0] - 3.0  # noqa: E731
    config = sj.SweepConfig(
        MODELS["polar power drag"], y0s, 2.0, params,
        {"num_points": 11, "rtol": 1e-9, "events": (event,), "progress": False},
    )  # fmt: skip
    with pytest.raises(ValueError, match=r"options\.events\[0\] holds the function"):
        sj.save(config, tmp_path / "s.sjz")
    back = sj.load(
        sj.save(config, tmp_path / "s.sjz", functions="by_name"),
        functions={"options.events[0]": event},
    )
    _same_bits(config.model, back.model)
    assert back.y0s.tobytes() == config.y0s.tobytes() and back.t1 == 2.0
    assert back.params.keys() == config.params.keys()
    assert back.options == config.options
    with pytest.raises(ValueError, match="are not sweep's keyword arguments"):
        sj.SweepConfig(config.model, y0s, 2.0, params, {"step_size": 1})


# -- refusals ----------------------------------------------------------------------------------


def _rewrite(path, edit_body=None, members=None):
    """Rewrite a saved file: edit its structure (and recompute its checksum, so that only the
    edit itself can be refused) and add or replace members."""
    with zipfile.ZipFile(path) as archive:
        contents = {name: archive.read(name) for name in archive.namelist()}
    body = json.loads(contents["spherejax.json"])
    body.pop("checksum")
    contents.update(members or {})
    if edit_body is not None:
        edit_body(body)
    for key in body["arrays"]:
        body["arrays"][key] = hashlib.sha256(contents[f"arrays/{key}.npy"]).hexdigest()
    compact = json.dumps(body, sort_keys=True, separators=(",", ":")).encode()
    body["checksum"] = hashlib.sha256(compact).hexdigest()
    contents["spherejax.json"] = json.dumps(body).encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in contents.items():
            archive.writestr(name, data)


@pytest.fixture
def saved(tmp_path):
    return sj.save(MODELS["ball paraboloid"], tmp_path / "model.sjz")


def test_the_rewriter_itself_keeps_a_file_loadable(saved):
    _rewrite(saved)
    _same_bits(MODELS["ball paraboloid"], sj.load(saved))


def test_a_truncated_file_is_refused(saved):
    data = saved.read_bytes()
    for size in (len(data) // 2, len(data) - 30, 10):
        saved.write_bytes(data[:size])
        with pytest.raises(ValueError, match="not loaded: it is truncated or not a spherejax"):
            sj.load(saved)


def test_an_edited_file_is_refused(saved):
    with zipfile.ZipFile(saved) as archive:
        contents = {name: archive.read(name) for name in archive.namelist()}
    body = json.loads(contents["spherejax.json"])
    body["root"]["fields"]["rolling"] = "marble"  # an edit without a new checksum
    contents["spherejax.json"] = json.dumps(body).encode()
    with zipfile.ZipFile(saved, "w") as archive:
        for name, data in contents.items():
            archive.writestr(name, data)
    with pytest.raises(ValueError, match="checksum of its spherejax.json does not match"):
        sj.load(saved)


def test_an_edited_array_is_refused(saved):
    with zipfile.ZipFile(saved) as archive:
        contents = {name: archive.read(name) for name in archive.namelist()}
    buffer = io.BytesIO()
    np.save(buffer, np.asarray(7.0))
    contents["arrays/a0.npy"] = buffer.getvalue()
    with zipfile.ZipFile(saved, "w") as archive:
        for name, data in contents.items():
            archive.writestr(name, data)
    with pytest.raises(ValueError, match="the array a0 does not match its checksum"):
        sj.load(saved)


def test_an_unknown_class_is_refused(saved):
    def rename(body):
        body["root"]["fields"]["surface"]["class"] = "os.system"

    _rewrite(saved, rename)
    with pytest.raises(ValueError, match="names the class 'os.system', which is not one of"):
        sj.load(saved)


def test_a_pickle_is_refused(saved):
    buffer = io.BytesIO()
    np.save(buffer, np.asarray([{"a": 1}], dtype=object), allow_pickle=True)
    _rewrite(saved, members={"arrays/a0.npy": buffer.getvalue()})
    with pytest.raises(ValueError, match="the array a0 carries a pickle"):
        sj.load(saved)
    _rewrite(saved, members={"payload.pkl": b"\x80\x04K\x01."})
    with pytest.raises(ValueError, match=r"unexpected members \['payload.pkl'\]"):
        sj.load(saved)


def test_a_newer_format_is_refused(saved):
    def newer(body):
        body["format_version"] = 99

    _rewrite(saved, newer)
    with pytest.raises(ValueError, match="format version 99, newer than this spherejax's 1"):
        sj.load(saved)


def test_only_library_objects_are_saved(tmp_path):
    with pytest.raises(ValueError, match="writes a model, a FitResult or a SweepConfig"):
        sj.save({"a": np.ones(2)}, tmp_path / "x.sjz")
    with pytest.raises(ValueError, match='functions must be "refuse" or "by_name"'):
        sj.save(MODELS["ball grid"], tmp_path / "x.sjz", functions="pickle")


def test_the_command_simulates_a_saved_model_and_refuses_a_bad_file(tmp_path, capsys):
    from spherejax import cli

    path = sj.save(MODELS["polar power drag"], tmp_path / "model.sjz")
    argv = ["simulate", "--model", str(path), "--t1", "0.5", "--num-points", "5", "--json"]
    assert cli.main([*argv, "--y0", "1,0,0,1"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["run"] == str(path) and summary["status"].startswith("SUCCESS")
    assert cli.main(argv) == 2  # a model without a start
    assert "give --t1 and, for a saved model, --y0" in capsys.readouterr().err
    path.write_bytes(path.read_bytes()[:100])
    assert cli.main([*argv, "--y0", "1,0,0,1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "not loaded: it is truncated" in err, err


def test_a_value_its_class_refuses_is_refused(saved):
    def slide(body):
        body["root"]["fields"]["rolling"] = "sliding"

    _rewrite(saved, slide)
    with pytest.raises(ValueError, match="not loaded: .*rolling"):
        sj.load(saved)

"""Tests of qlwr.control: the policy kernel against its twins, files, specs."""

from __future__ import annotations

import json
import zipfile
from dataclasses import replace
from pathlib import Path

import numba
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from qlwr.approx import KNNRegressor, LWRRegressor, NadarayaWatsonRegressor
from qlwr.control import (
    CONTROLLER_TYPES,
    ApproximatorController,
    Controller,
    ControllerFileError,
    ForwardController,
    KernelRegressionController,
    KNNController,
    LWRController,
    NNController,
    RandomController,
    TableController,
    first_collision_runs,
    load_controller,
    load_controller_file,
    load_qsource,
    save_controller,
    start_poses,
)
from qlwr.control import io as cio
from qlwr.control.policy import _policy_actions
from qlwr.learn import Quantizer, TrainConfig, Trainer
from qlwr.sim.rng import make_state

from reference import control as ref

TRAIN_STEPS = 1_500_000


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="session")
def trainer() -> Trainer:
    cfg = TrainConfig(steps=TRAIN_STEPS, seed=3, history_every=50_000, checkpoint_every=500_000)
    t = Trainer(cfg)
    t.run()
    return t


@pytest.fixture(scope="session")
def run(trainer):
    return trainer.result()


@pytest.fixture(scope="session")
def run_dir(trainer, tmp_path_factory) -> Path:
    return trainer.write_outputs(tmp_path_factory.mktemp("runs") / "a1")


def observations(run, n=400, seed=0) -> np.ndarray:
    """IR readings over every level, exact centroids and thresholds, some bumps."""
    rng = np.random.default_rng(seed)
    obs = np.zeros((n, 8))
    half, quarter = n // 2, n - n // 4
    obs[:, :4] = rng.choice([0.0, 3, 8, 9, 20, 30, 31, 60, 100, 101, 180, 255], size=(n, 4))
    obs[:half, :4] = np.rint(rng.uniform(0, 255, size=(half, 4)) * rng.random((half, 1)))
    obs[:quarter, 4:] = rng.random((quarter, 4)) < 0.15
    x, _, states = run.sample_points()
    pick = rng.integers(0, len(x), size=n - quarter)
    obs[quarter:, :4] = x[pick, :4]  # queries exactly at sample points
    obs[quarter:, 4] = run.quantizer.bump_codes()[states[pick]] > 0
    return obs


def exact(controller) -> bool:
    """Whether the twin reproduces the kernel bit for bit: not for the network's
    matrix products nor the degree-1 solve (Cholesky here, np.linalg there)."""
    if controller.kind == "nn":
        return False
    return controller.kind != "lwr" or controller.estimator.degree == 0


def kernel_policy(controller, obs, seed=0):
    actions = np.zeros(len(obs), dtype=np.int64)
    q = np.zeros((len(obs), 4))
    spec = controller.kernel_spec()
    _policy_actions(obs, make_state(seed), spec, actions, q)
    return actions, q


CONTROLLERS = {
    "table": lambda r: TableController.from_run(r),
    "lwr": lambda r: LWRController.from_run(r),
    "lwr-n1.5-deg1": lambda r: LWRController.from_run(r, power=1.5, degree=1),
    "lwr-n0": lambda r: LWRController.from_run(r, power=0.0),
    "lwr-gaussian": lambda r: LWRController.from_run(r, kernel="gaussian", bandwidth=20.0),
    "lwr-tricube": lambda r: LWRController.from_run(r, kernel="tricube"),
    "lwr-bump-scale": lambda r: LWRController.from_run(r, group=50.0),
    "lwr-bump-plain": lambda r: LWRController.from_run(r, group=None, n_neighbors=4),
    "lwr-min-visits": lambda r: LWRController.from_run(r, min_visits=100),
    "knn": lambda r: KNNController.from_run(r, k=5),
    "knn-1": lambda r: KNNController.from_run(r, k=1, group=None),
    "kernel": lambda r: KernelRegressionController.from_run(r, bandwidth=15.0),
    "kernel-idw": lambda r: KernelRegressionController.from_run(r, kernel="inverse_distance"),
    "nn": lambda r: NNController.from_run(r, random_state=0, max_iter=200),
    "nn-relu": lambda r: NNController.from_run(
        r, size=(6, 5), activation="relu", random_state=1, max_iter=100
    ),
    "nn-logistic": lambda r: NNController.from_run(
        r, size=4, activation="logistic", random_state=2, max_iter=100
    ),
}


@pytest.fixture(scope="session")
def controllers(run):
    import warnings

    from sklearn.exceptions import ConvergenceWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        return {name: make(run) for name, make in CONTROLLERS.items()}


# --------------------------------------------------------------------------- policy kernel
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_policy_kernel_matches_twin(name, controllers, run):
    ctrl = controllers[name]
    obs = observations(run)
    actions, q = kernel_policy(ctrl, obs)
    for m in range(len(obs)):
        a_ref, q_ref = ref.policy(ctrl, obs[m], None)
        if exact(ctrl):
            assert_array_equal(q[m], q_ref)
        else:
            assert_allclose(q[m], q_ref, rtol=1e-10, atol=1e-9)
        assert actions[m] == a_ref, (m, q[m])


@pytest.mark.parametrize("name", [n for n in CONTROLLERS if n != "table"])
def test_q_values_are_the_estimators_predictions(name, controllers, run):
    ctrl = controllers[name]
    for obs in observations(run, n=120, seed=1):
        x = ctrl.features(obs)
        q = ctrl.q_values(obs)
        expected = ctrl.estimator.predict(x[None, :])[0]
        if ctrl.kind == "nn":
            assert_allclose(q, expected, rtol=1e-12, atol=1e-9)
        else:
            assert_array_equal(q, ctrl.estimator.predict_one(x))
            assert_array_equal(q, expected)
        assert ctrl(obs) == ref.greedy(q)


def test_python_call_equals_kernel(controllers, run):
    obs = observations(run, n=100, seed=2)
    for ctrl in controllers.values():
        actions, q = kernel_policy(ctrl, obs)
        assert [ctrl(o) for o in obs] == actions.tolist()
        assert_array_equal(np.array([ctrl.q_values(o) for o in obs]), q)


def test_random_and_forward_match_twin():
    obs = np.zeros((500, 8))
    ctrl = RandomController(seed=5)
    actions, q = kernel_policy(ctrl, obs, seed=9)
    rng = make_state(9)
    assert actions.tolist() == [ref.policy(ctrl, o, rng)[0] for o in obs]
    assert np.isnan(q).all()
    assert set(actions.tolist()) == {0, 1, 2, 3}
    a, b = RandomController(seed=5), RandomController(seed=5)
    assert [a(o) for o in obs] == [b(o) for o in obs]
    assert [RandomController(seed=6)(o) for o in obs[:50]] != [a(o) for o in obs[:50]]
    assert a.q_values(obs[0]) is None
    fwd = ForwardController()
    assert kernel_policy(fwd, obs)[0].tolist() == [0] * len(obs)
    assert fwd(np.full(8, 255.0)) == 0 and fwd.q_values(obs[0]) is None


def test_unknown_group_falls_back_to_all_points(run):
    x, q, _ = run.sample_points()
    unbumped = x[:, 4] == 0
    est = LWRRegressor(n_neighbors=10, group_column=4).fit(x[unbumped], q[unbumped])
    ctrl = LWRController(est, run.quantizer)
    obs = observations(run, n=100, seed=4)
    obs[:, 4] = 1.0  # bumped: a group the estimator never saw
    actions, qs = kernel_policy(ctrl, obs)
    for m in range(len(obs)):
        a_ref, q_ref = ref.policy(ctrl, obs[m], None)
        assert_array_equal(qs[m], q_ref)
        assert actions[m] == a_ref
        assert_array_equal(qs[m], est.predict_one(ctrl.features(obs[m])))


def test_bump_each_quantizer():
    qz = Quantizer(bump="each")
    rng = np.random.default_rng(0)
    x = np.column_stack([rng.uniform(0, 255, (200, 4)), rng.integers(0, 16, 200)])
    y = rng.normal(size=(200, 4))
    ctrl = LWRController(LWRRegressor(group_column=4).fit(x, y), qz)
    obs = np.column_stack([rng.uniform(0, 255, (300, 4)), rng.random((300, 4)) < 0.4])
    actions, qs = kernel_policy(ctrl, obs)
    for m in range(len(obs)):
        assert ctrl.features(obs[m])[4] == qz.encode(obs[m]) // qz.n_ir_states
        a_ref, q_ref = ref.policy(ctrl, obs[m], None)
        assert_array_equal(qs[m], q_ref)
        assert actions[m] == a_ref
    table = TableController(rng.normal(size=(qz.n_states, 4)), qz)
    a, _ = kernel_policy(table, obs)
    assert a.tolist() == [ref.policy(table, o, None)[0] for o in obs]


# --------------------------------------------------------------------------- ties
def test_ties_go_to_the_lowest_action():
    qz = Quantizer()
    q = np.zeros((qz.n_states, 4))
    q[1] = [1.0, 3.0, 3.0, 2.0]
    q[2] = [5.0, 5.0, 5.0, 5.0]
    q[3] = [-1.0, -2.0, 0.5, 0.5]
    ctrl = TableController(q, qz)
    obs = np.zeros(8)
    assert ctrl(obs) == 0  # state 0: all zero
    for state, action in [(1, 1), (2, 0), (3, 2)]:
        levels, _ = qz.decode(state)
        o = np.zeros(8)
        o[:4] = [(0.0, 20.0, 50.0, 200.0)[lv] for lv in levels]
        assert qz.encode(o) == state
        assert ctrl(o) == action
        assert kernel_policy(ctrl, o[None, :])[0][0] == action
    # a regression whose predictions tie everywhere
    rng = np.random.default_rng(0)
    x = np.column_stack([rng.uniform(0, 255, (50, 4)), np.zeros(50)])
    flat = LWRController(LWRRegressor().fit(x, np.ones((50, 4))), qz)
    assert {flat(np.append(rng.uniform(0, 255, 4), np.zeros(4))) for _ in range(20)} == {0}


# --------------------------------------------------------------------------- packing
def test_specs_share_one_type_signature(controllers):
    specs = [c.kernel_spec() for c in controllers.values()]
    specs += [RandomController(0).kernel_spec(), ForwardController().kernel_spec()]
    qz = Quantizer()
    voronoi = qz.with_points(qz.bin_centres())
    specs.append(TableController(np.zeros((qz.n_states, 4)), voronoi).kernel_spec())
    sigs = {numba.typeof(s) for s in specs}
    assert len(sigs) == 1
    assert all(len(s) == 19 for s in specs)


def test_rule_of_thumb_network_is_small(controllers, run):
    import warnings

    from sklearn.exceptions import ConvergenceWarning

    n = len(run.sample_points()[0])
    nn = controllers["nn"]
    assert nn.estimator.n_weights_ < n / 10
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        big = NNController.from_run(run, size="oversized", random_state=0, max_iter=50)
    assert big.estimator.n_weights_ > n
    obs = observations(run, n=60, seed=3)
    a, q = kernel_policy(big, obs)
    for m in range(len(obs)):
        a_ref, q_ref = ref.policy(big, obs[m], None)
        assert_allclose(q[m], q_ref, rtol=1e-10, atol=1e-9)
        assert a[m] == a_ref


def test_approximator_validation(run):
    x, q, _ = run.sample_points()
    with pytest.raises(ValueError, match="inputs"):
        LWRController(LWRRegressor().fit(x[:, :4], q))
    with pytest.raises(ValueError, match="outputs"):
        LWRController(LWRRegressor().fit(x, q[:, 0]))
    with pytest.raises(ValueError, match="not fitted"):
        LWRController(LWRRegressor())
    with pytest.raises(TypeError, match="expected one of"):
        ApproximatorController(object())
    with pytest.raises(TypeError, match="LWRRegressor"):
        LWRController(KNNRegressor().fit(x, q))
    with pytest.raises(ValueError, match="kind"):
        ApproximatorController(KNNRegressor().fit(x, q), kind="lwr")
    with pytest.raises(ValueError, match="callable"):
        LWRController(LWRRegressor(kernel=lambda d: 1.0 / d).fit(x, q))
    with pytest.raises(ValueError, match="group"):
        LWRController.from_run(run, group="bumped")
    with pytest.raises(ValueError, match="group"):
        KernelRegressionController.from_run(run, group=3.0)
    with pytest.raises(ValueError, match="q: expected shape"):
        TableController(np.zeros((10, 4)))
    ctrl = TableController.from_run(run)
    with pytest.raises(ValueError, match="obs"):
        ctrl(np.zeros(5))
    assert isinstance(ApproximatorController(KNNRegressor().fit(x, q)), ApproximatorController)
    assert ApproximatorController(NadarayaWatsonRegressor().fit(x, q)).name == "kernel"


def test_state_of_and_names(controllers, run):
    obs = observations(run, n=20)
    for name, ctrl in controllers.items():
        assert ctrl.name == name.split("-")[0]
        assert ctrl.q_kind == ("table" if name == "table" else "lwr")
        for o in obs:
            assert ctrl.state_of(o) == run.quantizer.encode(o)


def test_custom_controller_has_no_file_format(tmp_path):
    class Spin(Controller):
        name = "spin"

        def __call__(self, obs):
            return 1

    c = Spin()
    assert c(np.zeros(8)) == 1 and c.kernel_spec() is None and c.q_values(np.zeros(8)) is None
    with pytest.raises(TypeError, match="built-in"):
        c.save(tmp_path / "spin.npz")


# --------------------------------------------------------------------------- files
def test_save_load_round_trip(controllers, run, tmp_path):
    obs = observations(run, n=200, seed=7)
    every = {**controllers, "random": RandomController(seed=4), "forward": ForwardController()}
    for name, ctrl in every.items():
        path = tmp_path / f"{name}.npz"
        if name == "table":
            assert save_controller(ctrl, path) == path
        else:
            ctrl.save(path)
        with np.load(path, allow_pickle=False) as npz:
            header = json.loads(npz["header"].tobytes().decode("utf-8"))
        assert header["format"] == "qlwr-controller" and header["version"] == 1
        assert header["kind"] == ctrl.kind and header["kind"] in CONTROLLER_TYPES
        back = load_controller_file(path)
        assert type(back) is type(ctrl) and back.name == ctrl.name
        a0, q0 = kernel_policy(ctrl, obs, seed=1)
        a1, q1 = kernel_policy(back, obs, seed=1)
        assert_array_equal(a0, a1)
        assert_array_equal(q0, q1)
        assert [back(o) for o in obs[:30]] == [ctrl(o) for o in obs[:30]]
    assert load_controller_file(tmp_path / "random.npz").seed == 4
    assert load_controller(str(tmp_path / "lwr.npz")).name == "lwr"


def _write(path: Path, header: dict | None, **arrays) -> Path:
    members = dict(arrays)
    if header is not None:
        members["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(path, **members)
    return path


def test_bad_files_are_named_in_the_error(controllers, tmp_path):
    good = tmp_path / "good.npz"
    controllers["table"].save(good)
    with np.load(good) as npz:
        header = json.loads(npz["header"].tobytes().decode())
        q = npz["q"]

    cases = {
        "garbage.npz": "not a readable",
        "truncated.npz": "not a readable",
        "noheader.npz": "no 'header'",
        "format.npz": "format",
        "version.npz": "version 99",
        "kind.npz": "unknown controller kind 'telepathy'",
        "corrupt.npz": "SHA-256",
        "missing.npz": "missing member",
        "shape.npz": "member 'q'",
        "content.npz": "cannot rebuild the table controller",
        "json.npz": "not valid JSON",
    }
    (tmp_path / "garbage.npz").write_bytes(b"not a zip file at all")
    (tmp_path / "truncated.npz").write_bytes(good.read_bytes()[:200])
    _write(tmp_path / "noheader.npz", None, q=q)
    _write(tmp_path / "format.npz", {**header, "format": "other"}, q=q)
    _write(tmp_path / "version.npz", {**header, "version": 99}, q=q)
    _write(tmp_path / "kind.npz", {**header, "kind": "telepathy"}, q=q)
    _write(tmp_path / "corrupt.npz", header, q=q + 1.0)
    _write(tmp_path / "missing.npz", header)
    _write(tmp_path / "shape.npz", header, q=q[:10])
    bad_q = {**header, "arrays": {"q": {"dtype": "<f8", "shape": [10, 4]}}}
    _write(tmp_path / "content.npz", bad_q, q=q[:10])
    with zipfile.ZipFile(tmp_path / "json.npz", "w") as zf:
        with zf.open("header.npy", "w") as f:
            np.lib.format.write_array(f, np.frombuffer(b"{not json", dtype=np.uint8))
    for name, message in cases.items():
        path = tmp_path / name
        with pytest.raises(ControllerFileError, match=message) as info:
            load_controller_file(path)
        assert str(path) in str(info.value)
        assert isinstance(info.value, ValueError)
    with pytest.raises(FileNotFoundError):
        load_controller_file(tmp_path / "absent.npz")


# --------------------------------------------------------------------------- specs
def test_load_controller_specs(run_dir, tmp_path, monkeypatch):
    assert isinstance(load_controller("random"), RandomController)
    assert load_controller("random?seed=3").seed == 3
    assert isinstance(load_controller("forward"), ForwardController)
    table = load_controller(f"table:{run_dir}")
    assert isinstance(table, TableController) and table.source == str(run_dir)
    lwr = load_controller(f"lwr:{run_dir}?power=1.5&degree=1&n_neighbors=8")
    assert isinstance(lwr, LWRController)
    p = lwr.estimator.get_params()
    assert (p["power"], p["degree"], p["n_neighbors"]) == (1.5, 1, 8)
    assert load_controller(f"knn:{run_dir}?k=3").estimator.n_neighbors == 3
    assert load_controller(f"kernel:{run_dir}?bandwidth=12").estimator.bandwidth == 12
    assert isinstance(load_controller(str(run_dir)), LWRController)
    assert load_controller(f"lwr:{run_dir}?group=none").estimator.group_column is None
    with pytest.raises(ValueError, match="unknown option"):
        load_controller(f"lwr:{run_dir}?pwer=2")
    with pytest.raises(ValueError, match="malformed"):
        load_controller(f"lwr:{run_dir}?power")
    with pytest.raises(FileNotFoundError):
        load_controller("no-such-controller")
    with pytest.raises(FileNotFoundError):
        load_controller(f"table:{tmp_path / 'nothing'}")
    with pytest.raises(ValueError, match="takes no run"):
        load_controller("forward:somewhere")

    # a kind alone: $QLWR_RUN, else the most recent run under ./runs
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv(cio.RUN_ENV, raising=False)
    with pytest.raises(FileNotFoundError, match="QLWR_RUN"):
        load_controller("lwr")
    monkeypatch.setenv(cio.RUN_ENV, str(run_dir))
    assert load_controller("table").source == str(run_dir)
    monkeypatch.delenv(cio.RUN_ENV)
    runs = tmp_path / "runs" / "group"
    runs.mkdir(parents=True)
    (runs / "latest").symlink_to(run_dir, target_is_directory=True)
    assert cio.find_latest_run("runs") == Path("runs/group/latest")
    assert load_controller("lwr").source == str(Path("runs/group/latest"))


def test_controllers_from_runs_carry_both_q_rows(run_dir, run):
    obs = observations(run, n=10, seed=5)
    for spec in (f"table:{run_dir}", f"lwr:{run_dir}"):
        ctrl = load_controller(spec)
        for o in obs:
            assert_array_equal(ctrl.qsource.table_q(o), run.q[run.quantizer.encode(o)])
            assert ctrl.qsource.lwr_q(o).shape == (4,)
    src = load_qsource(run_dir)
    lwr = LWRController.from_run(run)
    for o in obs:
        assert_array_equal(src.lwr_q(o), lwr.q_values(o))
        assert_array_equal(src.table_q(o), run.q[run.quantizer.encode(o)])
    assert load_qsource(run_dir / "qtable.npz").table is not None


def test_load_qsource_from_a_saved_controller(controllers, tmp_path, run):
    lwr_path = tmp_path / "lwr.npz"
    controllers["lwr"].save(lwr_path)
    table_path = tmp_path / "table.npz"
    controllers["table"].save(table_path)
    o = observations(run, n=1)[0]
    assert load_qsource(lwr_path).table_q(o) is None
    assert_array_equal(load_qsource(lwr_path).lwr_q(o), controllers["lwr"].q_values(o))
    assert_array_equal(load_qsource(table_path).table_q(o), controllers["table"].q_values(o))
    with pytest.raises(FileNotFoundError):
        load_qsource(tmp_path / "none")


def test_viewer_uses_the_loader(run_dir, run):
    from qlwr.viewer.controllers import load_qsource as viewer_qsource
    from qlwr.viewer.controllers import make_controller, q_estimates, quantized_state

    ctrl = make_controller(f"lwr:{run_dir}")
    o = observations(run, n=1)[0]
    table_q, lwr_q = q_estimates(ctrl, o)
    assert table_q is not None and lwr_q is not None
    assert quantized_state(ctrl, o, None) == run.quantizer.encode(o)
    assert viewer_qsource(str(run_dir)).table_q(o) is not None
    with pytest.raises(ValueError, match="nothing"):
        make_controller(f"table:{run_dir}/nothing")


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("random?seed=nan", "seed: expected an integer in [0, 2**64), got nan"),
        ("random?seed=-1", "seed: expected an integer in [0, 2**64), got -1"),
        ("random?seed=1&seed=2", "option(s) ['seed'] given more than once"),
        ("lwr:RUN?power=1&power=3", "option(s) ['power'] given more than once"),
        ("nn:RUN?oversize_factor=nan", "oversize_factor only applies with size=oversized"),
        ("nn:RUN?size=100000000", "makes 1,000,000,004 weights; expected at most 1,000,000"),
    ],
)
def test_bad_controller_options_are_refused_in_one_line(run_dir, spec, message):
    with pytest.raises(ValueError) as info:
        load_controller(spec.replace("RUN", str(run_dir)))
    assert message in str(info.value) and "\n" not in str(info.value), str(info.value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (b"[]", "run.json: expected a JSON object, got list"),
        (b'{"summary": {}}', "run.json: config: missing"),
        (b'{"config": [1]}', "run.json: config: missing"),
        (b'{"config": {"steps": "many"}}', "run.json: config: not the parameters of a run"),
        (b'{"config": {"ste', "run.json: not valid JSON"),
        (b'{"config": "\xff\xfe"}', "run.json: not UTF-8 text (byte 12)"),
    ],
)
def test_a_damaged_run_record_is_named_in_one_line(run_dir, tmp_path, text, message):
    import shutil

    from qlwr.learn.trainer import load_run

    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy)
    (copy / "run.json").write_bytes(text)
    for load in (load_run, lambda d: load_controller(f"table:{d}")):
        with pytest.raises(ValueError) as info:
            load(copy)
        assert str(copy / "run.json") in str(info.value) and message in str(info.value)
        assert "\n" not in str(info.value)


@pytest.mark.parametrize("activation", ["relu", "tanh"])
def test_network_kind_equals_its_numpy_twin_and_runs_in_the_kernels(activation: str) -> None:
    """``KIND_NET`` (the deep baselines' policies, any network on the observation):
    the kernel's scores and actions are the NumPy forward pass, and the evaluation's
    compiled loops give the same runs as its Python loop calling the controller."""
    from itertools import pairwise

    from qlwr.control.base import KernelController
    from qlwr.control.policy import ACTIVATION_IDS, KIND_NET, ControllerSpec, Network
    from qlwr.presets import load_preset

    rng = np.random.default_rng(5)
    sizes = [8, 16, 12, 4]
    layers = [(rng.normal(size=(a, b)), rng.normal(size=b)) for a, b in pairwise(sizes)]
    high = np.array([255.0] * 4 + [1.0] * 4)
    net = Network(
        sizes=np.array(sizes),
        weights=np.concatenate([np.concatenate([W.ravel(), b]) for W, b in layers]),
        activation=ACTIVATION_IDS[activation],
        mean=np.zeros(8),
        scale=high,
    )
    controller = KernelController(
        ControllerSpec.make(KIND_NET, np.zeros((1, 1)), False, 4, network=net), n_obs=8
    )
    world = load_preset("default").world("arena1")
    actions = set()
    for obs in ref.visited_observations(world, controller, high):
        scores = ref.net_forward(layers, activation, obs / high)
        assert controller(obs) == ref.greedy(scores)
        actions.add(controller(obs))
        assert_allclose(controller._work[:4], scores, rtol=1e-12, atol=1e-12)
    assert len(actions) > 1  # the net is not a constant policy: the test can tell
    poses = start_poses(world, 6, seed=2)
    fast = first_collision_runs(world, controller, poses, max_steps=3_000)
    slow = first_collision_runs(world, lambda o: controller(o), poses, max_steps=3_000)
    assert_array_equal(fast.steps, slow.steps)
    assert_array_equal(fast.metres, slow.metres)
    with pytest.raises(ValueError, match="mean, scale: expected shape"):
        ControllerSpec.make(
            KIND_NET, np.zeros((1, 1)), False, 4, network=replace(net, mean=np.zeros(7))
        )

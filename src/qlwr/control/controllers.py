"""The built-in controllers: random, forward, Q-table, and the approximators of the Q-table.

Every one of them runs inside the compiled evaluation kernels (see
:mod:`qlwr.control.policy`) and chooses, apart from the random and forward
controllers, the action with the largest Q-value, the lowest index among ties.

* :class:`RandomController`: uniformly random actions (the thesis' Brownian baseline).
* :class:`ForwardController`: always forward; it meets the nearest wall.
* :class:`TableController`: quantise the observation, take that row of the Q-table.
* :class:`ApproximatorController`: Q-values from a fitted approximator of the
  Q-table sample points (:mod:`qlwr.approx`), queried at the raw IR readings and the
  bump code; :class:`LWRController`, :class:`KernelRegressionController`,
  :class:`KNNController` and :class:`NNController` build one from a training run.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from qlwr.approx import KNNRegressor, LWRRegressor, MLPApproximator, NadarayaWatsonRegressor
from qlwr.approx.weights import KERNEL_IDS
from qlwr.control.base import KernelController
from qlwr.control.input_maps import InputMap
from qlwr.control.policy import (
    ACTIVATION_IDS,
    KIND_FORWARD,
    KIND_MLP,
    KIND_RANDOM,
    KIND_REGRESSION,
    KIND_TABLE,
    REG_KNN,
    REG_LWR,
    REG_NW,
    ControllerSpec,
    Network,
    Regression,
    SamplePoints,
)
from qlwr.learn.quantize import Quantizer
from qlwr.learn.run_folder import QTABLE_FILE, TrainResult, load_run
from qlwr.sim.robot import N_ACTIONS

RunLike = TrainResult | os.PathLike[str] | str
"""A loaded training run, or the folder (or ``qtable.npz``) of one."""

_Params = dict[str, Any]
_Arrays = dict[str, np.ndarray]

GROUP_SEPARATE = "separate"
"""``group=`` value for infinite feature weighting of the bump code (thesis 5.5)."""


def _load(run_or_dir: RunLike) -> tuple[TrainResult, str | None]:
    """The run and, if it was given as a path, its folder."""
    if isinstance(run_or_dir, TrainResult):
        return run_or_dir, None
    path = Path(run_or_dir)
    if path.is_file() and path.name == QTABLE_FILE:
        path = path.parent
    return load_run(path), str(path)


def _group_args(group: str | float | None, n_ir: int, finite_ok: bool = True) -> dict[str, Any]:
    """Estimator keywords for the bump column ``n_ir`` of the sample points."""
    if group is None:
        return {"group_column": None}
    if group == GROUP_SEPARATE:
        if not finite_ok:
            return {"group_column": n_ir}
        return {"group_column": n_ir, "group_scale": np.inf}
    if finite_ok and isinstance(group, (int, float)) and not isinstance(group, bool):
        scale = float(group)
        if np.isfinite(scale) and scale >= 0.0:
            return {"group_column": n_ir, "group_scale": scale}
        if scale == np.inf:
            return {"group_column": n_ir, "group_scale": np.inf}
    expected = "'separate', None or a scale >= 0" if finite_ok else "'separate' or None"
    raise ValueError(f"group: expected {expected}, got {group!r}")


# --------------------------------------------------------------------------- simple
class RandomController(KernelController):
    """Uniformly random actions.

    Called directly it draws from its own seeded xoshiro generator
    (:attr:`rng_state`); inside the evaluation kernels it draws from each run's
    generator, so that runs are reproducible whatever the thread scheduling.

    Parameters
    ----------
    seed
        Seed of the generator (``None``: fresh entropy).
    n_actions
        Number of actions to choose from.

    Examples
    --------
    >>> import numpy as np
    >>> ctrl = RandomController(seed=0)
    >>> 0 <= ctrl(np.zeros(8)) < 4
    True
    """

    kind = "random"
    name = "random"

    def __init__(self, seed: int | None = None, n_actions: int = N_ACTIONS) -> None:
        self.seed = seed
        spec = ControllerSpec.make(KIND_RANDOM, Quantizer().table, False, n_actions)
        super().__init__(spec, n_obs=None, seed=seed)

    def _file_params(self) -> dict[str, Any]:
        return {"seed": self.seed, "n_actions": self.n_actions}

    @classmethod
    def _from_file(
        cls, params: _Params, quantizer: _Params | None, arrays: _Arrays
    ) -> RandomController:
        seed = params.get("seed")
        return cls(None if seed is None else int(seed), int(params.get("n_actions", N_ACTIONS)))


class ForwardController(KernelController):
    """Always drives forward (action 0).

    Examples
    --------
    >>> import numpy as np
    >>> ForwardController()(np.zeros(8))
    0
    """

    kind = "forward"
    name = "forward"

    def __init__(self) -> None:
        super().__init__(ControllerSpec.make(KIND_FORWARD, Quantizer().table, False))

    @classmethod
    def _from_file(
        cls, params: _Params, quantizer: _Params | None, arrays: _Arrays
    ) -> ForwardController:
        return cls()


# --------------------------------------------------------------------------- table
class _QuantizedController(KernelController):
    """Shared by the controllers that read the observation through a quantiser."""

    quantizer: Quantizer

    def state_of(self, obs: np.ndarray) -> int:
        """The quantised (Q-table) state of ``obs``."""
        return int(self.quantizer.encode(self._obs(obs)))

    def _file_quantizer(self) -> dict[str, Any]:
        return self.quantizer.to_dict()


class TableController(_QuantizedController):
    """Greedy action of a discrete Q-table: quantise, then argmax over the row.

    Parameters
    ----------
    q : array-like of shape (n_states, n_actions)
        The Q-table; row ``s`` belongs to state ``s`` of ``quantizer``.
    quantizer
        Maps observations to states (default: the thesis' 512 states); its
        nearest-centroid mode (the partition of an iterated-VQ run) is honoured.

    Examples
    --------
    >>> import numpy as np
    >>> q = np.zeros((512, 4))
    >>> q[0] = [1.0, 3.0, 3.0, 2.0]  # state 0: nothing in sight, no bump
    >>> TableController(q)(np.zeros(8))  # tie between actions 1 and 2: the lower wins
    1
    """

    kind = "table"
    name = "table"
    q_kind = "table"

    def __init__(self, q: Any, quantizer: Quantizer | None = None) -> None:
        self.quantizer = Quantizer() if quantizer is None else quantizer
        table = np.array(q, dtype=np.float64, order="C")
        qz = self.quantizer
        if table.ndim != 2 or table.shape != (qz.n_states, N_ACTIONS):
            raise ValueError(
                f"q: expected shape ({qz.n_states}, {N_ACTIONS}) (the quantiser's states x "
                f"actions), got {table.shape}"
            )
        if not np.isfinite(table).all():
            raise ValueError("q: expected finite Q-values")
        table.setflags(write=False)
        self.q = table
        spec = ControllerSpec.make(
            KIND_TABLE, qz.table, qz.bump_each, N_ACTIONS, q=table, points=qz.points
        )
        super().__init__(spec, n_obs=qz.n_obs)

    @classmethod
    def from_run(cls, run_or_dir: RunLike) -> TableController:
        """The representative Q-table of a training run.

        Parameters
        ----------
        run_or_dir
            A :class:`~qlwr.learn.trainer.TrainResult` or a run folder.
        """
        run, source = _load(run_or_dir)
        ctrl = cls(run.q, run.quantizer)
        ctrl.source = source
        return ctrl

    def _file_arrays(self) -> dict[str, np.ndarray]:
        return {"q": self.q}

    @classmethod
    def _from_file(
        cls, params: _Params, quantizer: _Params | None, arrays: _Arrays
    ) -> TableController:
        return cls(arrays["q"], Quantizer.from_dict(quantizer))


# --------------------------------------------------------------------------- approximators
_ESTIMATOR_KINDS: dict[type, str] = {
    LWRRegressor: "lwr",
    NadarayaWatsonRegressor: "kernel",
    KNNRegressor: "knn",
    MLPApproximator: "nn",
}


def _regression_spec(est: Any, kind: str, qz: Quantizer, imap: InputMap) -> ControllerSpec:
    a = est.export_arrays()
    gc = int(a["group_column"])
    samples = SamplePoints(
        X=a["X"],
        Y=a["y"],
        offsets=a["group_offsets"],
        groups=a["groups"],
        X_fallback=a["X_fallback"],
        group_col=gc,
        mean=a["mean"],
        scale=a["scale"],
    )
    if kind == "lwr":
        kernel = str(a["kernel"])
        kid = KERNEL_IDS[kernel]
        bandwidth = float(a["bandwidth"])
        if kernel == "inverse_distance":
            param = float(a["power"])
        else:
            param = -1.0 if np.isnan(bandwidth) else bandwidth
        regression = Regression(
            reg=REG_LWR,
            k=int(a["n_neighbors"]),
            kernel_id=kid,
            param=param,
            degree=int(a["degree"]),
            ridge=float(a["ridge"]),
        )
    elif kind == "knn":
        regression = Regression(reg=REG_KNN, k=int(a["n_neighbors"]))
    else:
        kernel = str(a["kernel"])
        param = float(a["bandwidth"]) if kernel == "gaussian" else float(a["power"])
        regression = Regression(reg=REG_NW, kernel_id=KERNEL_IDS[kernel], param=param)
    return ControllerSpec.make(
        KIND_REGRESSION,
        qz.table,
        qz.bump_each,
        N_ACTIONS,
        samples=samples,
        regression=regression,
        input_map=imap,
    )


def _mlp_spec(est: MLPApproximator, qz: Quantizer, imap: InputMap) -> ControllerSpec:
    sizes = [est.n_features_in_] + [W.shape[1] for W in est.coefs_]
    layers = zip(est.coefs_, est.intercepts_, strict=True)
    flat = np.concatenate([np.concatenate([W.ravel(), b.ravel()]) for W, b in layers])
    return ControllerSpec.make(
        KIND_MLP,
        qz.table,
        qz.bump_each,
        N_ACTIONS,
        network=Network(
            sizes=np.array(sizes),
            weights=flat,
            activation=ACTIVATION_IDS[est.activation],
            mean=est.x_mean_,
            scale=est.x_scale_,
            y_mean=est.y_mean_,
            y_scale=est.y_scale_,
        ),
        input_map=imap,
    )


class ApproximatorController(_QuantizedController):
    """Greedy action of a continuous approximation of the Q-function.

    The query is the raw IR readings followed by the bump code of the observation's
    quantised state (the layout of
    :meth:`~qlwr.learn.trainer.TrainResult.sample_points`); the Q-values are exactly
    the estimator's prediction there (up to rounding for the network), the action
    the lowest-index one of the largest.

    Parameters
    ----------
    estimator
        A fitted :class:`~qlwr.approx.LWRRegressor`,
        :class:`~qlwr.approx.NadarayaWatsonRegressor`,
        :class:`~qlwr.approx.KNNRegressor` or :class:`~qlwr.approx.MLPApproximator`
        with ``n_ir + 1`` inputs and one output per action.
    quantizer
        Computes the bump code and :meth:`state_of` (default: the thesis' quantiser).
    kind
        ``"lwr"``, ``"kernel"``, ``"knn"`` or ``"nn"``; default: from the estimator.
    input_map
        How the query measures the IR readings (:mod:`qlwr.control.input_maps`;
        default: counts, the thesis'); the estimator must have been fitted on sample
        points mapped the same way (as :meth:`LWRController.from_run` does).

    Raises
    ------
    ValueError
        If the estimator does not fit the kind or the quantiser, or cannot be
        exported (an LWR with a callable kernel).
    TypeError
        If the estimator is none of the four.
    """

    kind = "approximator"
    q_kind = "lwr"
    estimator_type: ClassVar[type | None] = None

    def __init__(
        self,
        estimator: Any,
        quantizer: Quantizer | None = None,
        kind: str | None = None,
        input_map: InputMap | None = None,
    ) -> None:
        self.quantizer = Quantizer() if quantizer is None else quantizer
        self.input_map = InputMap() if input_map is None else input_map
        qz = self.quantizer
        found = next((k for t, k in _ESTIMATOR_KINDS.items() if isinstance(estimator, t)), None)
        if found is None:
            names = ", ".join(t.__name__ for t in _ESTIMATOR_KINDS)
            raise TypeError(f"estimator: expected one of {names}, got {type(estimator).__name__}")
        if kind is not None and kind != found:
            raise ValueError(f"kind: {type(estimator).__name__} is kind {found!r}, not {kind!r}")
        want = self.estimator_type
        if want is not None and not isinstance(estimator, want):
            raise TypeError(
                f"{type(self).__name__}: expected a {want.__name__}, got {type(estimator).__name__}"
            )
        n_in = getattr(estimator, "n_features_in_", None)
        n_out = getattr(estimator, "n_outputs_", None)
        if n_in is None or n_out is None:
            raise ValueError(f"estimator: {type(estimator).__name__} is not fitted")
        single = bool(getattr(estimator, "_single_output", False))
        if n_in != qz.n_ir + 1 or n_out != N_ACTIONS or single:
            raise ValueError(
                f"estimator: expected {qz.n_ir + 1} inputs (IR readings and bump code) and "
                f"{N_ACTIONS} outputs (one per action), got {n_in} inputs and {n_out} outputs"
            )
        self.estimator = estimator
        self.kind = found
        self.name = found
        if found == "nn":
            spec = _mlp_spec(estimator, qz, self.input_map)
        else:
            spec = _regression_spec(estimator, found, qz, self.input_map)
        super().__init__(spec, n_obs=qz.n_obs)

    def features(self, obs: np.ndarray) -> np.ndarray:
        """The estimator's input for ``obs``: IR readings (mapped by :attr:`input_map`)
        then the bump code."""
        x = self._obs(obs)
        qz = self.quantizer
        code = qz.encode(x) // qz.n_ir_states
        ir = x[: qz.n_ir]
        if self.input_map.name != "counts":
            ir = self.input_map.apply(ir, qz.table)
        return np.append(ir, float(code))

    @property
    def params(self) -> dict[str, Any]:
        """The estimator's hyperparameters."""
        return self.estimator.get_params()

    def _export(self) -> dict[str, Any]:
        return self.estimator.export_arrays()

    def _file_params(self) -> dict[str, Any]:
        scalars = {k: v for k, v in self._export().items() if not isinstance(v, np.ndarray)}
        if self.input_map.name == "counts":
            return {"estimator": scalars}  # as files from before the maps
        return {"estimator": scalars, "input_map": self.input_map.to_dict()}

    def _file_arrays(self) -> dict[str, np.ndarray]:
        return {k: v for k, v in self._export().items() if isinstance(v, np.ndarray)}

    @classmethod
    def _from_file(
        cls, params: _Params, quantizer: _Params | None, arrays: _Arrays
    ) -> ApproximatorController:
        data: dict[str, Any] = dict(params["estimator"])
        data.update(arrays)
        est_cls = cls.estimator_type
        if est_cls is None:
            raise ValueError("no estimator type")
        est = est_cls.from_arrays(data)
        imap = InputMap.from_dict(params.get("input_map"))
        return cls(est, Quantizer.from_dict(quantizer), input_map=imap)

    @classmethod
    def _fit(
        cls,
        run: TrainResult,
        source: str | None,
        estimator: Any,
        min_visits: int,
        input_map: str = "counts",
    ) -> ApproximatorController:
        x, q, _ = run.sample_points(min_visits)
        if x.shape[0] == 0:
            raise ValueError(
                f"the run has no state visited at least {min_visits} times; train longer"
            )
        imap = InputMap.for_sensors(input_map, run.config.sensors)
        qz = run.quantizer
        if imap.name != "counts":
            x = x.copy()
            x[:, : qz.n_ir] = imap.apply(x[:, : qz.n_ir], qz.table)
        ctrl = cls(estimator.fit(x, q), qz, input_map=imap)
        ctrl.source = source
        return ctrl


class LWRController(ApproximatorController):
    """The thesis' controller: greedy on LWR of the Q-table (sections 4.4, 5.5).

    Use :meth:`from_run`, or pass a fitted :class:`~qlwr.approx.LWRRegressor`.
    """

    estimator_type = LWRRegressor

    @classmethod
    def from_run(
        cls,
        run_or_dir: RunLike,
        power: float = 2.0,
        degree: int = 0,
        n_neighbors: int = 10,
        kernel: str = "inverse_distance",
        bandwidth: float | None = None,
        group: str | float | None = GROUP_SEPARATE,
        min_visits: int = 1,
        ridge: float = 1e-6,
        input_map: str = "counts",
    ) -> LWRController:
        """Fit LWR to a run's sample points (visited states' centroids and Q-values).

        Parameters
        ----------
        run_or_dir
            A :class:`~qlwr.learn.trainer.TrainResult` or a run folder.
        power
            Exponent ``n`` of the weights ``1 / d^n`` (the thesis: 1 to 3, best 2).
        degree
            0: weighted mean of the neighbours' Q-values; 1: local linear fit.
        n_neighbors
            Sample points per query (the thesis: 10).
        kernel, bandwidth
            Weighting function (see :class:`~qlwr.approx.LWRRegressor`).
        group
            The bump code column: ``"separate"`` (bumped queries only see bumped
            sample points, the thesis' infinite feature weighting), a finite scale
            multiplying it inside the distance, or ``None`` (an ordinary feature).
        min_visits
            Only states visited at least this often become sample points.
        ridge
            Relative ridge of the degree-1 fit.
        input_map
            How distances measure the IR readings: ``"counts"`` (the thesis'),
            ``"log"``, ``"distance"`` or ``"levels"`` (:mod:`qlwr.control.input_maps`);
            the sample points and every query are mapped alike.

        Examples
        --------
        >>> from qlwr.learn import TrainConfig, Trainer
        >>> run = Trainer(TrainConfig(steps=100_000, checkpoint_every=50_000)).run()
        >>> ctrl = LWRController.from_run(run, power=2.0)
        >>> ctrl.name, ctrl.q_values(np.zeros(8)).shape, 0 <= ctrl(np.zeros(8)) < 4
        ('lwr', (4,), True)
        """
        run, source = _load(run_or_dir)
        n_ir = run.quantizer.n_ir
        est = LWRRegressor(
            n_neighbors=n_neighbors,
            power=power,
            degree=degree,
            kernel=kernel,
            bandwidth=bandwidth,
            ridge=ridge,
            **_group_args(group, n_ir),
        )
        return cls._fit(run, source, est, min_visits, input_map)  # type: ignore[return-value]


class KernelRegressionController(ApproximatorController):
    """Greedy on Nadaraya-Watson kernel regression over all sample points (thesis 2.11).

    Use :meth:`from_run`, or pass a fitted :class:`~qlwr.approx.NadarayaWatsonRegressor`.
    """

    estimator_type = NadarayaWatsonRegressor

    @classmethod
    def from_run(
        cls,
        run_or_dir: RunLike,
        kernel: str = "gaussian",
        bandwidth: float = 10.0,
        power: float = 2.0,
        group: str | None = GROUP_SEPARATE,
        min_visits: int = 1,
    ) -> KernelRegressionController:
        """Fit kernel regression to a run's sample points.

        Parameters
        ----------
        run_or_dir
            A :class:`~qlwr.learn.trainer.TrainResult` or a run folder.
        kernel
            ``"gaussian"`` (``bandwidth`` in IR counts) or ``"inverse_distance"``
            (``power``).
        bandwidth, power
            The kernel's parameter.
        group
            ``"separate"`` (bumped and unbumped sample points apart) or ``None``.
        min_visits
            Only states visited at least this often become sample points.
        """
        run, source = _load(run_or_dir)
        n_ir = run.quantizer.n_ir
        est = NadarayaWatsonRegressor(
            kernel=kernel, bandwidth=bandwidth, power=power, **_group_args(group, n_ir, False)
        )
        return cls._fit(run, source, est, min_visits)  # type: ignore[return-value]


class KNNController(ApproximatorController):
    """Greedy on the uniform mean of the ``k`` nearest sample points (thesis 2.11).

    Use :meth:`from_run`, or pass a fitted :class:`~qlwr.approx.KNNRegressor`.
    """

    estimator_type = KNNRegressor

    @classmethod
    def from_run(
        cls,
        run_or_dir: RunLike,
        k: int = 5,
        group: str | float | None = GROUP_SEPARATE,
        min_visits: int = 1,
    ) -> KNNController:
        """Fit k-NN to a run's sample points.

        Parameters
        ----------
        run_or_dir
            A :class:`~qlwr.learn.trainer.TrainResult` or a run folder.
        k
            Number of neighbours averaged.
        group
            As for :meth:`LWRController.from_run`.
        min_visits
            Only states visited at least this often become sample points.
        """
        run, source = _load(run_or_dir)
        n_ir = run.quantizer.n_ir
        est = KNNRegressor(n_neighbors=k, **_group_args(group, n_ir))
        return cls._fit(run, source, est, min_visits)  # type: ignore[return-value]


class NNController(ApproximatorController):
    """Greedy on a neural network fitted to the sample points (thesis 4.3, 5.4).

    Use :meth:`from_run`, or pass a fitted :class:`~qlwr.approx.MLPApproximator`.
    """

    estimator_type = MLPApproximator

    @classmethod
    def from_run(
        cls,
        run_or_dir: RunLike,
        size: str | int | tuple[int, ...] = "rule_of_thumb",
        random_state: int | None = 0,
        min_visits: int = 1,
        **mlp_params: Any,
    ) -> NNController:
        """Fit a network to a run's sample points.

        Parameters
        ----------
        run_or_dir
            A :class:`~qlwr.learn.trainer.TrainResult` or a run folder.
        size
            ``"rule_of_thumb"`` (at most one weight per 10 sample points),
            ``"oversized"`` (more weights than sample points) or explicit hidden
            layer sizes.
        random_state
            Seed of the weight initialisation.
        min_visits
            Only states visited at least this often become sample points.
        **mlp_params
            Further :class:`~qlwr.approx.MLPApproximator` parameters.
        """
        run, source = _load(run_or_dir)
        est = MLPApproximator(hidden_layer_sizes=size, random_state=random_state, **mlp_params)
        return cls._fit(run, source, est, min_visits)  # type: ignore[return-value]


CONTROLLER_TYPES: dict[str, type[KernelController]] = {
    "random": RandomController,
    "forward": ForwardController,
    "table": TableController,
    "lwr": LWRController,
    "kernel": KernelRegressionController,
    "knn": KNNController,
    "nn": NNController,
}
"""The built-in controller kinds by name (the ``kind`` of a saved controller)."""


__all__ = [
    "CONTROLLER_TYPES",
    "GROUP_SEPARATE",
    "ApproximatorController",
    "ForwardController",
    "KNNController",
    "KernelRegressionController",
    "LWRController",
    "NNController",
    "RandomController",
    "RunLike",
    "TableController",
]

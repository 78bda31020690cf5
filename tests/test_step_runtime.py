"""The kernels on the per-step path count no references (qlwr._numba, "jit_step").

Three checks: every kernel a step loop reaches is compiled without numba's
reference-counting runtime (or is inlined into one that is), apart from the few
listed kernels that allocate and free their own scratch; no such kernel returns an
array (its caller would free what it never counted); and in the machine code, fresh
from the compiler, no function on the step path calls ``NRT_incref`` or
``NRT_decref`` except those listed.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
import types
from importlib import import_module

import numba
import numpy as np
from numba.core.registry import CPUDispatcher

from qlwr._numba import sets_runtime, uses_runtime

STEP_LOOPS = (
    "qlwr.sim.kernels._run_random",
    "qlwr.sim.kernels._step_batch",
    "qlwr.sim.kernels._run_random_batch",
    "qlwr.sim.kernels._sense_batch",
    "qlwr.sim.soak._soak",
    "qlwr.learn.qlearning._train_chunk",
    "qlwr.learn.sarsa._sarsa_chunk",
    "qlwr.extended.online_lwr._online_steps",
    "qlwr.control.evaluate._first_collision_steps",
    "qlwr.control.evaluate._recovery_steps",
    "qlwr.control.evaluate._track_chunk",
    "qlwr.control.policy._policy_rows",
)
"""The loops over steps: training of every tabular method (iterated VQ runs
``_train_chunk`` on its Voronoi quantiser), the batch and vector-env kernels, the
first-collision and recovery runs of every controller kind, the batched policy."""

ALLOCATING = {
    "qlwr.approx._kernels._knn_indices": "the plain neighbour search's distance buffer",
    "qlwr.approx._kernels._knn_mean_one": "the k-NN controller's neighbour buffers",
    "qlwr.approx._kernels._local_linear": "the local linear fit's centring buffers",
}
"""Kernels reached from a step loop that keep the runtime: each allocates and frees
its own scratch and returns no array, so a caller without the runtime may call it."""


def _names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return names


def _callees(kernel: CPUDispatcher) -> list[CPUDispatcher]:
    """The numba kernels ``kernel``'s source names, directly or as ``module.name``."""
    glob = kernel.py_func.__globals__
    names = _names(kernel.py_func.__code__)
    found = []
    for name in names:
        value = glob.get(name)
        if isinstance(value, CPUDispatcher):
            found.append(value)
        elif isinstance(value, types.ModuleType):
            found.extend(
                getattr(value, attr)
                for attr in names
                if isinstance(getattr(value, attr, None), CPUDispatcher)
            )
    return found


def _key(kernel: CPUDispatcher) -> str:
    return f"{kernel.py_func.__module__}.{kernel.py_func.__name__}"


def _load(path: str) -> CPUDispatcher:
    module, name = path.rsplit(".", 1)
    return getattr(import_module(module), name)


def step_path() -> dict[str, CPUDispatcher]:
    """Every kernel reachable from :data:`STEP_LOOPS`, the loops included."""
    seen: dict[str, CPUDispatcher] = {}
    todo = [_load(p) for p in STEP_LOOPS]
    while todo:
        kernel = todo.pop()
        if _key(kernel) in seen or _key(kernel) in ALLOCATING:
            continue
        seen[_key(kernel)] = kernel
        todo.extend(_callees(kernel))
    return seen


def test_the_walk_finds_the_simulator_the_learner_and_the_controllers():
    path = step_path()
    for name in (
        "qlwr.sim.kernels._fan_scan",
        "qlwr.sim.kernels._scan_candidates",
        "qlwr.sim.rng.rand_normal",
        "qlwr.learn.quantize._grid_state",
        "qlwr.control.policy._mlp_forward",
        "qlwr.approx._kernels._lwr_neighbours_predict",
    ):
        assert name in path, name
    assert len(path) > 40


def test_every_kernel_on_the_step_path_runs_without_the_runtime():
    path = step_path()
    counted = sorted(
        key
        for key, kernel in path.items()
        if uses_runtime(kernel) and kernel.targetoptions.get("inline") != "always"
    )
    assert counted == [], f"compiled with reference counting: {counted}"
    for key in ALLOCATING:
        assert uses_runtime(_load(key)), f"{key} no longer allocates: move it to jit_step"


def test_the_runtime_check_sees_a_counting_kernel():
    @numba.njit
    def counting(a):
        return a.sum()

    assert uses_runtime(counting)
    assert not uses_runtime(_load("qlwr.learn.qlearning._train_chunk"))


def _array_returns(path: dict[str, CPUDispatcher]) -> list[str]:
    bad = []
    for key, kernel in path.items():
        for sig in kernel.nopython_signatures:
            if "array" in str(sig.return_type).lower():
                bad.append(f"{key} -> {sig.return_type}")
    return bad


def test_no_kernel_on_the_step_path_returns_an_array():
    from qlwr.control.controllers import TableController
    from qlwr.control.evaluate import first_collision_runs, start_poses
    from qlwr.learn.qlearning import QLearner, QLearningConfig
    from qlwr.learn.quantize import Quantizer
    from qlwr.sim.world import World

    world = World("arena1")
    learner = QLearner(world, Quantizer(), QLearningConfig(), seed=0)
    learner.run(200)
    poses = start_poses(world, 2, seed=0)
    first_collision_runs(world, TableController(learner.q, Quantizer()), poses, max_steps=50)
    path = step_path()
    assert any(kernel.nopython_signatures for kernel in path.values())
    assert _array_returns(path) == []


def test_an_array_return_is_seen():
    @numba.njit
    def view(a):
        return a[1:]

    view(np.zeros(3))
    assert _array_returns({"view": view}) == [f"view -> {view.nopython_signatures[0].return_type}"]


_IR_SCRIPT = textwrap.dedent(
    """
    import json, re
    from qlwr.control import evaluate
    from qlwr.control.controllers import LWRController
    from qlwr.control.evaluate import first_collision_runs, start_poses
    from qlwr.learn import TrainConfig, Trainer
    from qlwr.learn.qlearning import _train_chunk
    from qlwr.sim.world import World

    world = World("arena1")
    run = Trainer(TrainConfig(steps=20_000, history_every=10_000, checkpoint_every=10_000)).run()
    poses = start_poses(world, 2, seed=0)
    first_collision_runs(world, LWRController.from_run(run, power=2.0), poses, max_steps=50)
    counted = {}
    for kernel in (_train_chunk, evaluate._first_collision_steps):
        for ir in kernel.inspect_llvm().values():
            for name, body in re.findall(r"^define [^@]*@(\\S+?)\\((.*?)^}", ir, re.M | re.S):
                n = len(re.findall(r"call void @NRT_(?:incref|decref)", body))
                if n:
                    counted[name] = max(counted.get(name, 0), n)
    print(json.dumps(counted))
    """
)


def _demangle(name: str) -> str:
    """``qlwr.sim.kernels._fan_scan`` from numba's Itanium-style mangled name."""
    parts = []
    pos = name.find("_ZN") + 3
    while pos < len(name) and name[pos].isdigit():
        digits = re.match(r"\d+", name[pos:]).group()
        pos += len(digits)
        parts.append(name[pos : pos + int(digits)])
        pos += int(digits)
    return ".".join(parts)


def test_the_demangler_reads_numba_names():
    assert _demangle("_ZN4qlwr3sim7kernels9_fan_scanB3v13B56c8tJTIeFIjx") == (
        "qlwr.sim.kernels._fan_scan"
    )


def test_no_function_on_the_step_path_counts_references_in_its_machine_code(tmp_path):
    env = {**os.environ, "QLWR_NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    done = subprocess.run(
        [sys.executable, "-c", _IR_SCRIPT],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    counted = json.loads(done.stdout.strip().splitlines()[-1])
    offenders = {}
    for name, n in counted.items():
        if name.startswith(("_ZN7cpython", "cfunc.", "NRT_")):
            continue  # the Python-facing wrappers (boxing) and the runtime's own code
        qualified = _demangle(name)
        if qualified not in ALLOCATING:
            offenders[qualified or name] = n
    assert offenders == {}, f"reference counting on the step path: {offenders}"


def _package_kernels() -> dict[str, CPUDispatcher]:
    import pkgutil

    import qlwr

    found = {}
    for info in pkgutil.walk_packages(qlwr.__path__, "qlwr."):
        if info.name.startswith(("qlwr.baselines", "qlwr.viewer", "qlwr.cli")):
            continue  # PyTorch, pygame and the command line: no kernels of their own
        module = import_module(info.name)
        for value in vars(module).values():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == info.name:
                found[_key(value)] = value
    return found


def test_every_kernel_of_the_package_states_its_runtime():
    # numba compiles a kernel that leaves the runtime unset with its caller's setting.
    kernels = _package_kernels()
    assert len(kernels) > 80
    unset = sorted(key for key, kernel in kernels.items() if not sets_runtime(kernel))
    assert unset == []

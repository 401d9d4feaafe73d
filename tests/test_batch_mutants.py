"""BatchEvaluator (rrr_analysis.kinematics.batch): batched results against numpy row by row,
the chunking and padding, the caches of maps and native code, and every refusal whole.

Each test builds its own ``BatchEvaluator()`` (the package's models are built before a test
runs, so only a fresh evaluator runs ``__init__`` under the test) and a toy Function whose
rows numpy recomputes by hand.
"""

import gc
import weakref

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_analysis import _compile
from rrr_analysis import kinematics as kin
from rrr_analysis.kinematics import batch
from rrr_analysis.kinematics.batch import BatchEvaluator


def _toy(name="toy"):
    """Inputs p (3) and q (2); outputs w (1) first, then u (3): widths that differ."""
    p, q = ca.SX.sym("p", 3), ca.SX.sym("q", 2)
    u = ca.vertcat(p[0] * q[0], p[1] - q[1], p[2] + 2 * p[0])
    w = p[0] + 2 * p[1] + 3 * p[2] + q[0] * q[1]
    return ca.Function(name, [p, q], [w, u], ["p", "q"], ["w", "u"])


def _toy_numpy(P, Q):
    P = np.atleast_2d(P)
    Q = np.broadcast_to(np.atleast_2d(Q), (P.shape[0], 2))
    w = P[:, 0] + 2 * P[:, 1] + 3 * P[:, 2] + Q[:, 0] * Q[:, 1]
    u = np.column_stack([P[:, 0] * Q[:, 0], P[:, 1] - Q[:, 1], P[:, 2] + 2 * P[:, 0]])
    return w[:, None], u


def _rows(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-2, 2, (n, 3)), rng.uniform(-2, 2, (n, 2))


def _spy_mapped(monkeypatch):
    rows, mapped = [], BatchEvaluator.mapped

    def spy(self, f, n):
        rows.append(n)
        return mapped(self, f, n)

    monkeypatch.setattr(BatchEvaluator, "mapped", spy)
    return rows


def test_named_inputs_give_every_output_by_name_as_numpy_computes_it():
    P, Q = _rows(5)
    got = BatchEvaluator().evaluate(_toy(), p=P, q=Q)
    w, u = _toy_numpy(P, Q)
    assert list(got) == ["w", "u"]  # f.name_out() order, each under its own name
    assert got["w"].shape == (5, 1) and got["u"].shape == (5, 3)
    assert_allclose(got["w"], w, rtol=1e-14, atol=1e-14)
    assert_allclose(got["u"], u, rtol=1e-14, atol=1e-14)


def test_named_inputs_are_matched_by_name_not_by_the_order_given():
    P, Q = _rows(4, seed=1)
    ev = BatchEvaluator()
    got = ev.evaluate(_toy(), q=Q, p=P)
    w, u = _toy_numpy(P, Q)
    assert_allclose(got["w"], w, rtol=1e-14, atol=1e-14)
    assert_allclose(got["u"], u, rtol=1e-14, atol=1e-14)


def test_positional_inputs_give_a_list_in_output_order():
    P, Q = _rows(3, seed=2)
    got = BatchEvaluator().evaluate(_toy(), P, Q)
    w, u = _toy_numpy(P, Q)
    assert isinstance(got, list) and len(got) == 2
    assert_allclose(got[0], w, rtol=1e-14, atol=1e-14)
    assert_allclose(got[1], u, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("q_shape", ["flat", "one_row"])
def test_a_single_row_input_is_broadcast_to_every_row(q_shape):
    P, Q = _rows(6, seed=3)
    q = Q[0] if q_shape == "flat" else Q[:1]
    got = BatchEvaluator().evaluate(_toy(), p=P, q=q)
    w, u = _toy_numpy(P, np.tile(Q[0], (6, 1)))
    assert_allclose(got["w"], w, rtol=1e-14, atol=1e-14)
    assert_allclose(got["u"], u, rtol=1e-14, atol=1e-14)


def test_a_single_pose_gives_one_row_and_no_map(monkeypatch):
    rows = _spy_mapped(monkeypatch)
    P, Q = _rows(1, seed=4)
    ev = BatchEvaluator()
    got = ev.evaluate(_toy(), p=P[0], q=Q[0])
    assert rows == [1]
    w, u = _toy_numpy(P, Q)
    assert got["w"].shape == (1, 1) and got["u"].shape == (1, 3)
    assert_allclose(got["u"], u, rtol=1e-14, atol=1e-14)
    assert_allclose(got["w"], w, rtol=1e-14, atol=1e-14)


def test_whole_numbers_are_taken_as_floats():
    got = BatchEvaluator().evaluate(_toy(), p=[[1, 2, 3], [4, 5, 6]], q=[3, 2])
    assert_allclose(got["w"], [[1 + 4 + 9 + 6], [4 + 10 + 18 + 6]], rtol=0, atol=0)
    assert_allclose(got["u"], [[3, 0, 5], [12, 3, 14]], rtol=0, atol=0)


def test_rows_that_do_not_broadcast_are_refused():
    P, Q = _rows(4)
    with pytest.raises(ValueError):
        BatchEvaluator().evaluate(_toy(), p=P, q=Q[:3])


# (rows, CHUNK) -> the rows of each mapped call: chunks of at most CHUNK, the last padded to
# the next power of two (at most CHUNK), and one row left as one row
CHUNKING = {
    "one chunk padded": (5, 64, [8]),
    "exact power of two": (8, 64, [8]),
    "two full chunks and a padded last": (11, 4, [4, 4, 4]),
    "a chunk and a shorter padded last": (11, 8, [8, 4]),
    "last chunk of one row": (5, 4, [4, 1]),
    "chunk of one": (3, 1, [1, 1, 1]),
    "chunk not a power of two": (7, 6, [6, 1]),
    "padding stops at the chunk": (5, 6, [6]),
    "three rows pad to four": (3, 64, [4]),
    "two rows stay two": (2, 64, [2]),
}


@pytest.mark.parametrize(("n", "chunk", "maps"), CHUNKING.values(), ids=CHUNKING.keys())
def test_rows_are_chunked_by_the_package_chunk_and_padded_to_a_power_of_two(
        monkeypatch, n, chunk, maps):
    monkeypatch.setattr(kin, "CHUNK", chunk)  # read at every call: the package's setting
    assert batch.chunk_size() == chunk
    rows = _spy_mapped(monkeypatch)
    P, Q = _rows(n, seed=n + chunk)
    got = BatchEvaluator().evaluate(_toy(), p=P, q=Q)
    assert rows == maps
    w, u = _toy_numpy(P, Q)
    assert_allclose(got["w"], w, rtol=1e-14, atol=1e-14)
    assert_allclose(got["u"], u, rtol=1e-14, atol=1e-14)


def test_the_default_chunk_is_the_packages():
    assert batch.chunk_size() == kin.CHUNK


def test_a_map_is_built_once_per_function_and_rows():
    ev, f, g = BatchEvaluator(), _toy(), _toy()  # g: same name and arithmetic, another object
    four = ev.mapped(f, 4)
    assert ev.mapped(f, 4) is four
    assert ev.mapped(f, 8) is not four and ev.mapped(f, 8).size_in(0) == (3, 8)
    assert ev.mapped(g, 4) is not four
    assert ev.mapped(f, 1) is f  # one row: the Function itself


def test_a_map_runs_on_the_documented_threads():
    ev, f = BatchEvaluator(), _toy()
    assert batch.THREADS == 2
    fm = ev.mapped(f, 4)
    assert fm.class_name() == "ThreadMap"
    assert fm.name() == f.map(4, "thread", batch.THREADS).name()  # 2 threads named in it
    assert fm.size_in(0) == (3, 4) and fm.size_in(1) == (2, 4) and fm.size_out(1) == (3, 4)
    assert fm.name_in() == ["p", "q"] and fm.name_out() == ["w", "u"]


def test_the_map_cache_keeps_its_function_alive():
    """The cache is keyed by id(f): f must live as long as its entry, so its id stays its own."""
    ev, f = BatchEvaluator(), _toy()
    alive = weakref.ref(f)
    ev.mapped(f, 4)
    del f
    gc.collect()
    assert alive() is not None


def _spy_native(monkeypatch):
    calls, native = [], _compile.compiled

    def spy(f):
        calls.append(f)
        return native(f)

    monkeypatch.setattr(_compile, "compiled", spy)
    return calls


def test_compiled_compiles_each_function_once_and_returns_the_native_one(monkeypatch):
    calls = _spy_native(monkeypatch)
    ev, f = BatchEvaluator(), _toy("toy_native")
    g = ev.compiled(f)
    assert calls == [f]
    assert g is _compile.compiled(f) and g is not f  # the loaded library, not f itself
    assert g.class_name() != f.class_name()
    calls.clear()
    assert ev.compiled(f) is g
    assert calls == []  # cached: no second compile
    other = _toy("toy_native")  # the same name: its own entry all the same
    assert ev.compiled(other) is not None and calls == [other]


def test_compiled_has_the_inputs_outputs_and_rows_of_the_function():
    ev, f = BatchEvaluator(), _toy("toy_native")
    g = ev.compiled(f)
    assert g.name() == f.name() and g.name_in() == ["p", "q"] and g.name_out() == ["w", "u"]
    P, Q = _rows(5, seed=9)
    got = ev.evaluate(g, p=P, q=Q)
    w, u = _toy_numpy(P, Q)
    assert_allclose(got["w"], w, rtol=1e-14, atol=1e-14)
    assert_allclose(got["u"], u, rtol=1e-14, atol=1e-14)


def test_the_native_cache_keeps_its_function_alive():
    ev, f = BatchEvaluator(), _toy("toy_native")
    alive = weakref.ref(f)
    ev.compiled(f)
    del f
    gc.collect()
    assert alive() is not None


def test_mixing_positional_and_named_inputs_is_refused_whole():
    P, Q = _rows(2)
    with pytest.raises(TypeError) as err:
        BatchEvaluator().evaluate(_toy(), P, q=Q)
    assert str(err.value) == "toy: give the inputs all by position or all by name"


REFUSED = {
    "missing": ({"p": 0}, "toy takes the inputs ['p', 'q']: missing ['q'], unknown []"),
    "unknown": ({"p": 0, "q": 0, "r": 0},
                "toy takes the inputs ['p', 'q']: missing [], unknown ['r']"),
    "both": ({"q": 0, "r": 0, "s": 0},
             "toy takes the inputs ['p', 'q']: missing ['p'], unknown ['r', 's']"),
}


@pytest.mark.parametrize(("names", "message"), REFUSED.values(), ids=REFUSED.keys())
def test_named_inputs_that_miss_or_add_are_refused_whole(names, message):
    inputs = {k: np.zeros((2, 3 if k == "p" else 2)) for k in names}
    with pytest.raises(TypeError) as err:
        BatchEvaluator().evaluate(_toy(), **inputs)
    assert str(err.value) == message


def _sparse(where):
    """f(x) = (x0 * x1, 0, x2 - x0) with the zero structural in the output, or the input
    sparse (x1 structurally zero: f then sees x = (x0, 0, x2))."""
    if where == "input":
        x = ca.SX.sym("x", ca.Sparsity.triplet(3, 1, [0, 2], [0, 0]))
        y = ca.vertcat(x[0] * x[1], x[1], x[2] - x[0])
    else:
        x = ca.SX.sym("x", 3)
        y = ca.SX(3, 1)
        y[0], y[2] = x[0] * x[1], x[2] - x[0]
    return ca.Function(f"sparse_{where}", [x], [y], ["x"], ["y"])


@pytest.mark.parametrize("where", ["input", "output"])
def test_sparse_functions_are_evaluated_row_by_row_as_well(monkeypatch, where):
    monkeypatch.setattr(kin, "CHUNK", 4)
    f = _sparse(where)
    assert not f.sparsity_in(0).is_dense() if where == "input" else \
        not f.sparsity_out(0).is_dense()
    X = np.random.default_rng(5).uniform(-2, 2, (7, 3))
    got = BatchEvaluator().evaluate(f, x=X)["y"]
    if where == "input":
        X = X.copy()
        X[:, 1] = 0.0  # a structural zero of the input: the value given there is not read
    assert got.shape == (7, 3)
    assert_allclose(got, np.column_stack([X[:, 0] * X[:, 1], np.zeros(7), X[:, 2] - X[:, 0]]),
                    rtol=1e-14, atol=1e-14)


def test_dense_means_every_input_and_output_dense():
    assert batch._dense(_toy()) and batch._dense(_toy().map(4))
    assert not batch._dense(_sparse("input"))
    assert not batch._dense(_sparse("output"))
    p = ca.SX.sym("p", 2)
    half = ca.Function("half", [p, ca.SX.sym("z", ca.Sparsity(2, 1))], [p, ca.SX(2, 1)])
    assert not batch._dense(half)


def test_the_models_batches_equal_its_per_pose_calls():
    """The package's own Functions: a batch of poses against one CasADi call per pose."""
    km = kin.model()
    P = np.column_stack([np.linspace(0.45, 0.55, 5), np.linspace(0.3, 0.4, 5),
                         np.linspace(-0.2, 0.2, 5)])
    got = km.batch.evaluate(km.reach, pose=P)
    for i, pose in enumerate(P):
        one = km.reach(pose=pose)
        for name in km.reach.name_out():
            assert_allclose(got[name][i], np.asarray(one[name]).ravel(), rtol=1e-14,
                            atol=1e-14)


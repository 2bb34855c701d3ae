"""The assembled (compiled and interpreted) Jacobian and Hessian equal CasADi's own AD of the whole NLP."""

import os
import shutil

import casadi as ca
import numpy as np
import pytest

from model.dynamics import model_functions
from model.ocp.derivatives import nlp_derivatives
from model.ocp.guess import constant_guess
from model.ocp.problem import Conditions, Structure, point_parameters
from model.ocp.transcription import HermiteSimpson

COND = Conditions(case="oei", kappa_deg=40.0, h_c_ft=40.0, delay_s=0.5)


@pytest.mark.parametrize("compiled", [True, False])
def test_assembly_matches_automatic_differentiation(vehicle, compiled):
    fns = model_functions()
    tr = HermiteSimpson(Structure(nodes=4, delay_nodes=2), fns)
    q = point_parameters(fns, vehicle, COND)
    rng = np.random.default_rng(0)
    w = constant_guess(tr, fns, vehicle, COND) * (1 + 0.05 * rng.standard_normal(tr.n_w))
    lam_g = rng.standard_normal(tr.lbg.size)
    ours = nlp_derivatives(tr, fns, compiled)
    nlp = tr.nlp
    g_ref = ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"], ca.jacobian(nlp["g"], nlp["x"])])
    lag = 0.7 * nlp["f"] + ca.dot(lam_g, nlp["g"])
    h_ref = ca.Function("h", [nlp["x"], nlp["p"]], [ca.triu(ca.hessian(lag, nlp["x"])[0])])
    g, J = ours["jac_g"](w, q)
    g0, J0 = g_ref(w, q)
    np.testing.assert_allclose(np.asarray(g), np.asarray(g0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ca.DM(J).full(), ca.DM(J0).full(), rtol=1e-10, atol=1e-10)
    H = ca.DM(ours["hess_lag"](w, q, 0.7, lam_g)).full()
    H0 = ca.DM(h_ref(w, q)).full()
    np.testing.assert_allclose(H, H0, rtol=1e-9, atol=1e-9 * np.max(np.abs(H0)))


@pytest.mark.parametrize("margin", [False, True])
def test_constraints_through_the_compiled_node_function_are_the_expressions_values_bitwise(vehicle, margin):
    """IPOPT's g (derivatives.nlp_constraints, f_bar compiled per evaluation) is the SX expression's g to the
    last bit: solves iterate exactly as they did on the SX virtual machine."""
    from model.ocp.derivatives import nlp_constraints

    fns = model_functions()
    tr = HermiteSimpson(Structure(nodes=5, delay_nodes=2, grading=1.6), fns, margin)
    rng = np.random.default_rng(1)
    q = point_parameters(fns, vehicle, COND)
    if margin:  # the margin problem's extra parameters: limits and scales, any positive numbers
        q = np.concatenate([q, 0.5 + rng.random(tr.nlp["p"].numel() - q.size)])
    w = np.abs(constant_guess(tr, fns, vehicle, COND) if not margin else
               np.append(constant_guess(HermiteSimpson(tr.structure, fns), fns, vehicle, COND), 0.3))
    w = w * (1 + 0.05 * rng.standard_normal(tr.n_w))
    ours = np.asarray(nlp_constraints(tr, fns, compiled=True)(w, q)).ravel()
    reference = np.asarray(ca.Function("g", [tr.w, tr.nlp["p"]], [tr.nlp["g"]])(w, q)).ravel()
    assert np.all(np.isfinite(reference))
    assert np.array_equal(ours, reference)


ASSEMBLY_STRUCTURE = Structure(nodes=4, delay_nodes=2)


def _assembly_nlp(monkeypatch):
    """An NLP of a small mesh whose assembly is deferred as a paper mesh's is, and its Deferred."""
    from model.ocp.driver import _NLP

    monkeypatch.setattr(_NLP, "assembly_min_nodes", 1)
    nlp = _NLP(ASSEMBLY_STRUCTURE, model_functions(), False)
    return nlp, nlp._deferred_assembly()


def test_compiled_assembly_is_the_sx_assembly_bitwise(vehicle, monkeypatch):
    """The per-structure assembly compiled to C (compiled.Deferred) gives IPOPT the SX virtual machine's g,
    Jacobian and Hessian to the last bit: a solve iterates the same whether or not its library was ready."""
    from model.ocp.derivatives import nlp_constraints

    nlp, deferred = _assembly_nlp(monkeypatch)
    fns, tr, sx = nlp.fns, nlp.transcription, deferred.sx()
    compiled = deferred.build_now()
    assert compiled is not None and all(f.class_name() != "SXFunction" for f in compiled)
    q = point_parameters(fns, vehicle, COND)
    rng = np.random.default_rng(2)
    w = constant_guess(tr, fns, vehicle, COND) * (1 + 0.05 * rng.standard_normal(tr.n_w))
    lam_g = rng.standard_normal(tr.lbg.size)
    vm, c = nlp_derivatives(tr, fns, True, sx[2:]), nlp_derivatives(tr, fns, True, compiled[2:])
    g_vm, g_c = nlp_constraints(tr, fns, True, sx[:2]), nlp_constraints(tr, fns, True, compiled[:2])
    for a, b in ((vm["jac_g"](w, q), c["jac_g"](w, q)),
                 ((vm["hess_lag"](w, q, 0.7, lam_g),), (c["hess_lag"](w, q, 0.7, lam_g),)),
                 ((g_vm(w, q),), (g_c(w, q),))):
        for x, y in zip(a, b, strict=True):
            assert x.sparsity().is_equal(y.sparsity())
            assert np.array_equal(np.asarray(x.nonzeros()), np.asarray(y.nonzeros()))
    assert nlp._accepted(compiled) is compiled  # and the probe a driver runs before using it agrees


def test_a_solve_moves_to_the_compiled_assembly_when_its_library_appears_and_answers_the_same(
        vehicle, tmp_path, monkeypatch):
    """A process starts on the SX assembly when the library is not built yet, and its drivers move to the library
    at their next solve once it appears: the same IPOPT iterates, bitwise. Where the library is there from the
    start, the SX assembly is never built."""
    from model.ocp.driver import _NLP, Driver, SolverOptions
    from model.ocp.problem import bounds

    _, built = _assembly_nlp(monkeypatch)
    built.build_now()  # in the shared cache (a no-op once built there)
    monkeypatch.setenv("HV_CACHE_DIR", str(tmp_path))
    (tmp_path / "hv_asm.building").write_text(str(os.getpid()))  # "a build is running": this test starts none
    fns = model_functions()
    nlp = _NLP(ASSEMBLY_STRUCTURE, fns, False)
    monkeypatch.setattr("model.ocp.driver.nlp_for", lambda *a, **k: nlp)
    driver = Driver(ASSEMBLY_STRUCTURE, fns, SolverOptions())
    tr = driver.transcription
    q = point_parameters(fns, vehicle, COND)
    lbx, ubx = tr.variable_bounds(bounds(vehicle, COND))
    w0 = np.clip(constant_guess(tr, fns, vehicle, COND), lbx, ubx)
    first = driver.solve(w0, q, lbx, ubx)
    assert not nlp.compiled_assembly and nlp.generation == 0
    shutil.copy(built.lib, tmp_path / built.lib.name)  # the library appears
    second = driver.solve(w0, q, lbx, ubx)
    assert nlp.compiled_assembly and nlp.generation == 1
    assert first.iterations == second.iterations > 0
    assert np.array_equal(first.w, second.w) and np.array_equal(first.lam_g, second.lam_g)
    fresh = _NLP(ASSEMBLY_STRUCTURE, fns, False)
    fresh.oracle("compiled")
    assert fresh.compiled_assembly and fresh._assembly is None  # found at once: no SX assembly built


def test_a_library_that_disagrees_with_the_sx_assembly_is_never_used(tmp_path, monkeypatch):
    from model.compiled import compile_functions
    from model.ocp.driver import _NLP

    nlp, deferred = _assembly_nlp(monkeypatch)
    monkeypatch.setenv("HV_CACHE_DIR", str(tmp_path))
    x = ca.SX.sym("x", 2)
    # The right names, other functions (what a stale or foreign library would hold).
    compile_functions(tuple(ca.Function(name, [x], [ca.sin(x)]) for name in _NLP.assembly_names))
    (planted,) = tmp_path.glob("hv_lib_*.so")
    target = tmp_path / deferred.lib.name
    shutil.copy(planted, target)
    nlp.oracle("compiled")
    assert not nlp.compiled_assembly and nlp._assembly is not None and nlp._assembly.ready() is None
    target.write_bytes(b"not a library")
    nlp2, _ = _assembly_nlp(monkeypatch)
    nlp2.oracle("compiled")
    assert not nlp2.compiled_assembly


def _released(lock, timeout_s: float = 30.0) -> bool:
    """Whether the builder removed its lock within the timeout (it does so just after renaming the library)."""
    import time

    end = time.monotonic() + timeout_s
    while lock.exists() and time.monotonic() < end:
        time.sleep(0.05)
    return not lock.exists()


def _probe_deferred(name: str):
    from model.compiled import Deferred

    x = ca.SX.sym("x", 3)
    f = ca.Function(name, [x], [ca.exp(x) * ca.sum1(x)])
    return f, Deferred(f"test {name}", lambda: (f,), (name,))


def test_a_deferred_library_is_built_in_the_background_and_then_used(tmp_path, monkeypatch):
    monkeypatch.setenv("HV_CACHE_DIR", str(tmp_path))
    f, d = _probe_deferred("hv_probe_bg")
    assert d.ready() is None  # not built yet: started
    assert (tmp_path / "hv_asm.building").exists() or d.lib.exists()
    (g,) = d.wait(300)
    assert g.class_name() != "SXFunction"
    v = np.array([0.3, -1.2, 2.5])
    assert np.array_equal(np.asarray(g(v)), np.asarray(f(v)))
    assert _released(tmp_path / "hv_asm.building")  # the builder cleans up after the library appears
    assert not list(tmp_path.glob("*.c")) and not list(tmp_path.glob("*.tmp"))


def test_one_library_is_built_at_a_time_and_a_dead_builders_lock_is_taken_over(tmp_path, monkeypatch):
    import subprocess
    import sys

    monkeypatch.setenv("HV_CACHE_DIR", str(tmp_path))
    lock = tmp_path / "hv_asm.building"
    lock.write_text(str(os.getpid()))  # a live builder
    _, d = _probe_deferred("hv_probe_lock")
    assert d.ready() is None and not list(tmp_path.glob("*.c"))  # none started beside it
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], check=True, capture_output=True,
                          text=True)
    lock.write_text(dead.stdout.strip())  # its builder is gone
    _, d2 = _probe_deferred("hv_probe_lock2")
    assert d2.wait(300) is not None
    assert _released(lock)


@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="process states from /proc (Linux)")
def test_a_stopped_or_zombie_builder_holds_no_lock(tmp_path):
    """A builder suspended with its sweep (SIGSTOP) used to keep every other library from being built on the
    machine for two hours; a killed one not yet reaped (a zombie) too."""
    import signal
    import subprocess
    import sys
    import time

    from model.compiled import _held, _process_state

    lock = tmp_path / "hv_asm.building"
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        lock.write_text(str(child.pid))
        assert _held(lock)  # running (or sleeping): it holds the lock
        os.kill(child.pid, signal.SIGSTOP)
        end = time.monotonic() + 10
        while _process_state(child.pid) != "T" and time.monotonic() < end:
            time.sleep(0.01)
        assert not _held(lock)
        os.kill(child.pid, signal.SIGCONT)
        end = time.monotonic() + 10
        while _process_state(child.pid) == "T" and time.monotonic() < end:
            time.sleep(0.01)
        assert _held(lock)
        child.kill()  # not waited for yet: a zombie
        end = time.monotonic() + 10
        while _process_state(child.pid) != "Z" and time.monotonic() < end:
            time.sleep(0.01)
        assert _process_state(child.pid) == "Z" and not _held(lock)
    finally:
        child.kill()
        child.wait()


def test_a_library_named_by_its_key_is_found_without_generating_c_and_probed(tmp_path, monkeypatch):
    """compile_functions(key=...): the second process finds the library by the key alone (no C generated); a
    library under that name that disagrees with the SX functions (stale, foreign, garbled) is not used: the
    source-hashed library is, with the SX functions' values. (Each planted library has a path this process has
    not loaded: a loaded library is never overwritten, here as in the builds, which rename into place.)"""
    from model import compiled

    monkeypatch.setenv("HV_CACHE_DIR", str(tmp_path))
    x = ca.SX.sym("x", 2)
    f = ca.Function("hv_test_f", [x], [ca.sin(x) * ca.exp(x[0])])
    arg = np.array([0.3, 0.7])
    (first,) = compiled.compile_functions((f,), key="test key")
    assert compiled.keyed_library((f,), "test key").exists()
    assert np.array_equal(np.asarray(first(arg)), np.asarray(f(arg)))

    generated = []
    real_source = compiled._source
    monkeypatch.setattr(compiled, "_source", lambda fs: generated.append(fs) or real_source(fs))
    (found,) = compiled.compile_functions((f,), key="test key")
    assert generated == [] and np.array_equal(np.asarray(found(arg)), np.asarray(f(arg)))

    # The right name, other C (a stale or foreign library): probed, refused, the source's own used.
    (other,) = compiled.compile_functions((ca.Function("hv_test_f", [x], [ca.cos(x)]),))
    (built,) = tmp_path.glob("hv_lib_*.so")
    shutil.copy(built, compiled.keyed_library((f,), "planted key"))
    generated.clear()
    (used,) = compiled.compile_functions((f,), key="planted key")
    assert len(generated) == 1 and np.array_equal(np.asarray(used(arg)), np.asarray(f(arg)))
    assert not np.array_equal(np.asarray(other(arg)), np.asarray(f(arg)))
    compiled.keyed_library((f,), "garbled key").write_bytes(b"not a library")
    (again,) = compiled.compile_functions((f,), key="garbled key")
    assert np.array_equal(np.asarray(again(arg)), np.asarray(f(arg)))

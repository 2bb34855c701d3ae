"""The code fingerprint follows what determines a solve: comments, docstrings, names and the vehicle file leave it
alone, a changed coefficient or tolerance moves it, and a changed search is a recorded decision."""

import ast
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from model.ocp.solve import STRATEGY_VERSION
from model.version import code_fingerprint, combine, fingerprint_parts, library_fingerprint, library_parts

pytestmark = pytest.mark.reliability

ROOT = Path(__file__).resolve().parents[1]
PRINT_PARTS = ("import json, model, model.version as v; p = v.fingerprint_parts(); "
               "print(json.dumps({'file': model.__file__, 'parts': p, 'fingerprint': v.combine(p)}))")


def _tree(tmp_path: Path, name: str) -> Path:
    """A copy of the model package and its configs (where model/paths.py looks for them)."""
    dst = tmp_path / name
    shutil.copytree(ROOT / "model", dst / "model", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "configs", dst / "configs")
    return dst


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, (path, old)
    path.write_text(text.replace(old, new))


def _start(tree: Path, tmp_path: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(tree), HV_CACHE_DIR=str(tmp_path / f"cache_{tree.name}"),
               PYTHONHASHSEED="12345")
    return subprocess.Popen([sys.executable, "-c", PRINT_PARTS], cwd=tree, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _result(proc: subprocess.Popen, tree: Path) -> dict:
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    result = json.loads(out)
    assert Path(result["file"]).is_relative_to(tree)  # the copy ran, not the installed package
    return result


def test_comments_docstrings_names_and_the_vehicle_file_keep_the_fingerprint_a_coefficient_moves_it(tmp_path):
    cosmetic, changed, options = _tree(tmp_path, "cosmetic"), _tree(tmp_path, "changed"), _tree(tmp_path, "options")
    # (a) what does not determine a solve: a comment, a docstring, the names of a function's inputs, a vehicle
    # parameter in the configuration (vehicle values are hashed per point, pipeline/sweep/grid.py)
    _edit(cosmetic / "model" / "dynamics.py", "    P = SymParams(p)\n    w, u, theta, q, Omega",
          "    P = SymParams(p)\n    # a comment added by the fingerprint test\n    w, u, theta, q, Omega")
    _edit(cosmetic / "model" / "rotor.py", '"""Proprotor thrust', '"""Edited docstring. Proprotor thrust')
    _edit(cosmetic / "model" / "dynamics.py", '["x", "c", "vbar", "P_a", "p"], ["xdot", "res"]',
          '["state", "control", "inflow", "power", "params"], ["rate", "residual"]')
    _edit(cosmetic / "configs" / "xv15.yaml", "K_ind: {value: 1.15", "K_ind: {value: 1.2")
    # (b) what does: one coefficient of a model formula, and one tolerance of the verification
    _edit(changed / "model" / "dynamics.py", "mu = U_t * ca.sqrt(C_T / 2.0)", "mu = U_t * ca.sqrt(C_T / 2.01)")
    _edit(changed / "model" / "ocp" / "verify.py", "INFLOW_TOLERANCE = 0.05", "INFLOW_TOLERANCE = 0.06")
    # (c) what decides which solves run, never a graph: an IPOPT option, a constant of the search, the strategy
    _edit(options / "model" / "ocp" / "driver.py", "tol: float = 1e-8", "tol: float = 1e-9")
    _edit(options / "model" / "ocp" / "margin.py", "MARGIN_MAX_RESTO_ITER = 20", "MARGIN_MAX_RESTO_ITER = 21")
    _edit(options / "model" / "ocp" / "solve.py", f"STRATEGY_VERSION = {STRATEGY_VERSION}",
          f"STRATEGY_VERSION = {STRATEGY_VERSION + 1}")
    procs = {tree: _start(tree, tmp_path) for tree in (cosmetic, changed, options)}
    here = fingerprint_parts()  # the real tree, meanwhile
    a, b, c = (_result(procs[t], t) for t in (cosmetic, changed, options))

    assert combine(here) == code_fingerprint()  # the cached value is the computed one
    assert a["parts"] == here and a["fingerprint"] == code_fingerprint()  # same in another place and process
    moved = {name for name in here if b["parts"][name] != here[name]}
    assert b["fingerprint"] != code_fingerprint()
    assert {"graph:f", "graph:f_bar", "graph:f_sim", "graph:nlp_plain", "constants"} <= moved
    assert not moved & {"fits", "solver", "strategy", "probe"}
    # The compiled libraries' names follow the graphs alone: a changed coefficient builds them again, a changed
    # option, constant or strategy does not (model.ocp.derivatives.model_key).
    assert combine(library_parts(here)) == library_fingerprint()
    assert combine(library_parts(b["parts"])) != library_fingerprint()
    assert c["fingerprint"] != code_fingerprint()
    assert {name for name in here if c["parts"][name] != here[name]} == {"solver", "constants", "strategy"}
    assert combine(library_parts(c["parts"])) == library_fingerprint()


def test_the_vehicle_file_is_not_read():
    """The fingerprint covers code and fits; parameters are per point (a changed config is a changed point)."""
    from model import version

    assert "VEHICLE_CONFIG" not in vars(version)
    assert len(code_fingerprint()) == 64


# The modules whose Python logic (not their graphs) decides what a solve returns; see STRATEGY_VERSION.
STRATEGY_MODULES = ("model/ocp/solve.py", "model/ocp/reference.py", "model/ocp/verify.py", "model/ocp/guess.py",
                    "model/ocp/problem.py", "model/ocp/driver.py", "model/ocp/result.py", "model/trim.py",
                    "model/ocp/margin.py", "model/roots.py")
# (STRATEGY_VERSION, code hash) last recorded: update both together, deliberately (see the test's message).
# Session 11: driver.py gives nlpsol an MX oracle with every derivative supplied and g evaluated through the
# compiled f_bar (the same evaluations bitwise: fig4_oei's every h0_ft, V0_kn, h_c, h_low, h_high and status
# compared), so STRATEGY_VERSION stays 9; solve.py and margin.py keep each mesh's variable bounds for the attempts of
# one search (the same numbers, built once). Session 16: driver.py passes SolverOptions.max_resto_iter to IPOPT and
# margin.py sets it (MARGIN_MAX_RESTO_ITER); the option and the constant are in the code fingerprint (every store
# goes stale with it), so STRATEGY_VERSION stays 10. Session 17: driver.py passes SolverOptions.max_hessian_perturbation
# and margin.py sets it (MARGIN_MAX_HESSIAN_PERTURBATION): in the fingerprint, every stored answer the same; 10 stays.
# Session 20: 12, the reference search's predicted warm starts and the probe of its ends (model/ocp/reference.py).
# Session 21: model/roots.py's brentq in place of scipy's (the same points evaluated and the same root, to the bit:
# tests/test_roots.py; every stored answer of the four paper specs the same), so 12 stays.
# Session 22: a worker builds less (the model once, however model_functions is called; the node and RK4 libraries
# found by the model's key; ray_duals without scipy.sparse; mapped functions cached): the same numbers, so 12 stays.
RECORDED = (12, "a2d6d5fbe4d349f6566c16cd9ef3fe773177fcd35a281d3cddfeacf24de7d737")


def strategy_code_hash(root: Path = ROOT) -> str:
    """sha256 of the strategy modules' syntax trees without docstrings: comments and layout do not count."""
    digest = hashlib.sha256()
    for rel in STRATEGY_MODULES:
        tree = ast.parse((root / rel).read_text())
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if (isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef) and body
                    and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                    and isinstance(body[0].value.value, str)):
                node.body = body[1:] or [ast.Pass()]
        digest.update(rel.encode() + ast.dump(tree).encode())
    return digest.hexdigest()


@pytest.mark.skipif(sys.version_info[:2] != (3, 11), reason="ast.dump's output differs between Python versions")
def test_a_change_to_the_search_logic_is_a_recorded_decision(tmp_path):
    digest = strategy_code_hash()
    tree = _tree(tmp_path, "strategy")
    _edit(tree / "model" / "ocp" / "solve.py", "    def spent(self, build_s: float) -> bool:\n",
          "    def spent(self, build_s: float) -> bool:\n        \"\"\"A docstring.\"\"\"\n        # and a comment\n")
    assert strategy_code_hash(tree) == digest
    _edit(tree / "model" / "ocp" / "solve.py", "cap = 0.8 * self.ground_rho()", "cap = 0.9 * self.ground_rho()")
    assert strategy_code_hash(tree) != digest
    assert (STRATEGY_VERSION, digest) == RECORDED, (
        "the code of the solve strategy changed (not only comments or docstrings). If stored results can "
        "change, bump STRATEGY_VERSION in model/ocp/solve.py (every stored point becomes stale); either way "
        f"record RECORDED = ({STRATEGY_VERSION}, {digest!r}) in tests/test_version.py")

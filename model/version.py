"""The model's code fingerprint: a hash of what determines a solve, not of the text that spells it.

Stored points carry it (through their hashes, pipeline/sweep/grid.py), so it decides what a rerun recomputes. It
covers, each as one named part:

- graph:*      CasADi's serialization of every symbolic function a solve evaluates (the dynamics, outputs and
               simulation functions, the wing block of the fits, the per-evaluation derivatives, the RK4 step
               and inflow check of the verification, the trim equations, and the NLP with its exact
               derivatives built for representative structures); inputs renamed, so only the graph counts
- fits         the aerodynamic fits (configs/aero_fits.json, parsed: layout does not count)
- margin       the landing margin's scales (configs/margin.yaml, parsed)
- solver       IPOPT's options, cold and warm, and SolverOptions' defaults
- constants    the plain-data module constants of the modules a solve runs (tolerances, bounds, options)
- probe        the numeric bounds and parameter vectors on a fixed probe vehicle (made-up numbers, never the
               configuration: vehicle parameters are hashed per point)
- strategy     STRATEGY_VERSION (model/ocp/solve.py): bumped by hand when the Python logic of the search
               (solve.py, reference.py, verify.py, guess.py, trim.py, ...) changes what a solve returns

A comment, docstring, formatting or name edit leaves every part alone; a changed coefficient changes a graph or
a constant. A changed CasADi may serialize differently and so marks everything stale (conservative). Computing
it builds the model and a few small NLPs (3-7 s on 2 cores, by load); the result is cached in memory and on disk
beside the compiled libraries, keyed by the exact text of model/**/*.py, the fits and the library versions (it is
a function of those), so a process usually reads it in milliseconds. `python -m model.version` prints the parts.

The library fingerprint is the graph parts alone: the compiled derivative libraries are named by it
(model.ocp.derivatives.model_key), so a changed IPOPT option, constant or strategy marks every store stale but
builds no library again (16-110 s of a core each, about 30 of them for the paper's and certification specs).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import os
import re
import sys
import time
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from model.paths import AERO_FITS_JSON, CONFIG_DIR, ROOT

MARGIN_CONFIG = CONFIG_DIR / "margin.yaml"  # the landing margin's scales (model/ocp/margin.py)

SCHEME = 1  # bump when what the fingerprint covers changes (the parts or how each is hashed)

# Modules whose module-level constants take part in a solve.
SOLVE_MODULES = ("model.aero", "model.dynamics", "model.forces", "model.normalization", "model.params",
                 "model.rotor", "model.smooth", "model.trim", "model.units", "model.ocp.problem",
                 "model.ocp.transcription", "model.ocp.derivatives", "model.ocp.driver", "model.ocp.guess",
                 "model.ocp.verify", "model.ocp.solve", "model.ocp.reference", "model.ocp.result",
                 "model.ocp.margin", "model.ocp.consistency")
_CONSTANT = re.compile(r"^_?[A-Z][A-Z0-9_]*$")


@lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """sha256 (hex) of everything that determines a solve apart from the point's own inputs (module docstring)."""
    return _cached()["fingerprint"]


@lru_cache(maxsize=1)
def library_fingerprint() -> str:
    """sha256 (hex) of the graph parts alone: what the compiled derivative libraries are a function of
    (model.ocp.derivatives.model_key). IPOPT's options, the search's strategy, the module constants and the probe
    change which solves run and with which numbers, never the C of a graph, so a change to them builds no library
    again; a constant that does reach a graph moves its graph part. (A library is also probed against its SX
    functions before it is used: model/ocp/driver.py.)"""
    return _cached()["library"]


def _cached() -> dict[str, str]:
    """Both fingerprints, from the cache file of this exact source (computed and written when it lacks one)."""
    key = _source_key()
    cached = _cache_file(key)
    try:
        data = json.loads(cached.read_text())
        if isinstance(data.get("fingerprint"), str) and isinstance(data.get("library"), str):
            return data
    except (OSError, ValueError, AttributeError):
        pass
    parts = fingerprint_parts()
    data = {"fingerprint": combine(parts), "library": combine(library_parts(parts))}
    try:  # another process may write the same file: each writes its own, then renames it
        cached.parent.mkdir(parents=True, exist_ok=True)
        partial = cached.with_suffix(f".{os.getpid()}.tmp")
        partial.write_text(json.dumps(data))
        os.replace(partial, cached)
    except OSError:
        pass  # an unwritable cache costs a few seconds per process, nothing else
    return data


def library_parts(parts: dict[str, str]) -> dict[str, str]:
    """The parts the compiled libraries depend on: the graphs (library_fingerprint)."""
    return {name: digest for name, digest in parts.items() if name.startswith("graph:")}


def combine(parts: dict[str, str]) -> str:
    """The fingerprint of named part hashes."""
    return hashlib.sha256(json.dumps({"scheme": SCHEME, "parts": parts}, sort_keys=True).encode()).hexdigest()


def fingerprint_parts() -> dict[str, str]:
    """Every part's sha256 (hex) by name, computed afresh (no cache): which part moved, when one did."""
    from model.dynamics import model_functions
    from model.ocp.margin import margin_scales
    from model.ocp.solve import STRATEGY_VERSION
    from model.params import ModelFeatures

    fns = model_functions()
    parts = {f"graph:{name}": _sha(_serialized(f)) for name, f in _graphs(fns).items()}
    # The optional terms (model.params.ModelFeatures) live in another build of the model: its functions too.
    every = model_functions(features=ModelFeatures(ground_effect=True, profile_drag_rise=True))
    for name in ("f", "f_bar", "f_sim", "outputs"):
        parts[f"graph:features:{name}"] = _sha(_serialized(getattr(every, name)))
    parts["fits"] = _sha(json.dumps(json.loads(AERO_FITS_JSON.read_text()), sort_keys=True))
    parts["margin"] = _sha(json.dumps(dataclasses.asdict(margin_scales()), sort_keys=True))
    parts["solver"] = _sha(_solver_options())
    parts["constants"] = _sha(json.dumps(_constants(), sort_keys=True))
    parts["probe"] = _sha(json.dumps(_probe(fns), sort_keys=True))
    parts["strategy"] = _sha(str(STRATEGY_VERSION))
    return parts


# Representative NLP structures: the smallest meshes, one plain and one with every optional branch of the
# transcription (pilot delay, graded mesh, constant nacelle). Their graphs grow with the mesh, not their code.
def _structures():
    from model.ocp.problem import Structure

    return {"plain": Structure(nodes=3), "delay": Structure(nodes=3, delay_nodes=2, grading=1.6,
                                                               constant_nacelle=True)}


def _graphs(fns) -> dict[str, ca.Function]:
    from model.ocp.derivatives import nlp_derivatives, node_functions
    from model.ocp.transcription import HermiteSimpson
    from model.ocp.verify import newton_inflow, rk4_step
    from model.trim import trim_residual

    flap = ca.SX.sym("flap")
    out = {"f": fns.f, "f_bar": fns.f_bar, "f_sim": fns.f_sim, "outputs": fns.outputs,
           "wing_block": ca.Function("wing_block", [flap], [ca.vertcat(*fns.aero.wing_block(flap))]),
           "trim_residual": trim_residual(fns), "newton_inflow": newton_inflow(fns),
           "rk4_step_16": rk4_step(fns, 16), "rk4_step_8": rk4_step(fns, 8)}
    out["node_fj"], out["node_fjh"] = node_functions(fns)[:2]  # node_f is node_fj's first output
    for label, structure in _structures().items():
        tr = HermiteSimpson(structure, fns)
        lbg, ubg = ca.DM(tr.lbg), ca.DM(tr.ubg)
        out[f"nlp_{label}"] = ca.Function("nlp", [tr.w, tr.nlp["p"]], [tr.nlp["f"], tr.nlp["g"], lbg, ubg])
        out[f"times_{label}"] = tr.times_s
        margin = HermiteSimpson(structure, fns, margin=True)
        out[f"margin_nlp_{label}"] = ca.Function("nlp", [margin.w, margin.nlp["p"]], [margin.nlp["f"], margin.nlp["g"]])
        if label == "plain":  # the assembly is the same for every structure (derivatives.py)
            earth = HermiteSimpson(structure, fns, earth_sink=True)  # touchdown_sink_earth = 1: its own rows
            out["nlp_plain_earth"] = ca.Function("nlp", [earth.w, earth.nlp["p"]], [earth.nlp["g"]])
            earth_margin = HermiteSimpson(structure, fns, margin=True, earth_sink=True)
            out["margin_nlp_plain_earth"] = ca.Function("nlp", [earth_margin.w, earth_margin.nlp["p"]],
                                                        [earth_margin.nlp["g"]])
            derivatives = nlp_derivatives(tr, fns, compiled=False)
            out["jac_g"], out["hess_lag"] = derivatives["jac_g"], derivatives["hess_lag"]
    return out


def _serialized(f: ca.Function) -> str:
    """An SX function rebuilt on fresh inputs with fixed names (names are not semantics), then serialized;
    an MX function (the derivative assembly, calling SX functions) as it is: expanding it costs seconds."""
    if not f.is_a("SXFunction"):
        return f.serialize()
    inputs = [ca.SX.sym(f"i{k}", f.sparsity_in(k)) for k in range(f.n_in())]
    return ca.Function("g", inputs, f.call(inputs)).serialize()


def _solver_options() -> str:
    import dataclasses

    from model.ocp.driver import SolverOptions

    o = SolverOptions()
    return json.dumps({"defaults": dataclasses.asdict(o), "cold": o.ipopt(False), "warm": o.ipopt(True)},
                      sort_keys=True)


def _constants() -> dict[str, object]:
    out = {}
    for module_name in SOLVE_MODULES:
        module = importlib.import_module(module_name)
        for name, value in vars(module).items():
            plain = _plain(value) if _CONSTANT.match(name) else None
            if plain is not None:
                out[f"{module_name}.{name}"] = plain
    return out


def _plain(value):
    """Plain data as JSON-able values (floats by repr: exact), None for anything else (classes, functions)."""
    if isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, np.ndarray):
        return [repr(float(v)) for v in value.ravel()] + [list(value.shape)]
    if isinstance(value, tuple | list):
        items = [_plain(v) for v in value]
        return None if any(i is None for i in items) else items
    if isinstance(value, dict):
        items = {str(k): _plain(v) for k, v in value.items()}
        return None if any(i is None for i in items.values()) else items
    return None


def _probe(fns) -> dict[str, object]:
    """Numeric code outside the graphs, on made-up parameter values: bounds, variable bounds, parameter vectors."""
    from model.ocp.problem import Conditions, bounds, point_parameters, start_on_ray
    from model.ocp.transcription import HermiteSimpson
    from model.params import FLAT_SCHEMA, Vehicle

    vehicle = Vehicle({name: 1.0 + k / 16.0 for k, name in enumerate(FLAT_SCHEMA)})
    out: dict[str, object] = {}
    for cond in (Conditions(), Conditions(case="aei", kappa_deg=-30.0, delay_s=0.5, i_n0_deg=None)):
        b = bounds(vehicle, cond)
        tag = f"{cond.case}:{cond.kappa_deg:g}"
        for label, structure in _structures().items():
            lbx, ubx = HermiteSimpson(structure, fns).variable_bounds(b)
            out[f"variable_bounds:{label}:{tag}"] = _plain(np.concatenate([lbx, ubx]))
        out[f"point_parameters:{tag}"] = _plain(point_parameters(fns, vehicle, cond))
        out[f"start_on_ray:{tag}"] = _plain(list(start_on_ray(vehicle, cond, 1.5)))
    return out


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _source_key() -> str:
    """What the fingerprint is a function of: the model's source text, the fits and the libraries' versions."""
    digest = hashlib.sha256(f"{SCHEME} {ca.__version__} {np.__version__} {sys.version}".encode())
    for path in sorted((ROOT / "model").rglob("*.py")) + [AERO_FITS_JSON, MARGIN_CONFIG]:
        digest.update(str(path.relative_to(ROOT)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def _cache_file(key: str) -> Path:
    from model.compiled import cache_dir

    return cache_dir() / "fingerprints" / f"{key[:32]}.json"


def main() -> None:
    """Print every part and the time it took to compute them afresh."""
    start = time.perf_counter()
    parts = fingerprint_parts()
    elapsed = time.perf_counter() - start
    for name, digest in sorted(parts.items()):
        print(f"{digest[:16]}  {name}")
    print(f"{combine(parts)}  fingerprint ({elapsed:.2f} s, {len(parts)} parts)")
    print(f"{combine(library_parts(parts))}  library fingerprint (the graph parts: compiled libraries' names)")


if __name__ == "__main__":
    main()

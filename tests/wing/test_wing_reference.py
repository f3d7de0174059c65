"""The wing deployment library (crate morphwing_wing) through its `deploy` example, against
independent references: scipy's solve_ivp on the same equations with the same events
(wing_ref.py), an independent derivation of the coupled model from the positions of every body,
the exact modal solution of the paper's chain (scipy.linalg.eigh), the paper's printed times,
and Python's CSV and XML parsers for the outputs.

Run: . tests/setup-env.sh && pytest tests/wing
(set MORPHWING_WING_DEPLOY_BIN to use an already built `deploy` example instead of building one)
"""

import csv
import json
import math
import os
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.integrate import solve_ivp

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import wing_ref as W  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[2]
MODELS = ["paper-chain", "nonlinear", "coupled"]


@pytest.fixture(scope="session")
def deploy_bin():
    """Built with the workspace in release (conftest.built), as every test binary."""
    given = os.environ.get("MORPHWING_WING_DEPLOY_BIN")
    if given:
        if not pathlib.Path(given).is_file():
            pytest.fail(f"MORPHWING_WING_DEPLOY_BIN={given} does not exist")
        return pathlib.Path(given)
    from conftest import built

    return built("morphwing_wing", example="deploy")


def deploy(bin_path, *args, check=True):
    p = subprocess.run([str(bin_path), *map(str, args)], capture_output=True, text=True, env={**os.environ, "RUST_BACKTRACE": "0"})
    if check:
        assert p.returncode == 0, f"deploy {' '.join(map(str, args))} failed:\n{p.stderr}"
    return p


def deploy_json(bin_path, model, n, lock=True, config=None):
    args = ["--units", n, "--model", model, "--json"]
    if not lock:
        args.append("--no-lock")
    if config:
        args += ["--config", config]
    return json.loads(deploy(bin_path, *args).stdout)


def write_config(tmp_path, overrides: dict) -> pathlib.Path:
    import yaml

    path = tmp_path / "wing.yaml"
    path.write_text(yaml.safe_dump(overrides))
    return path


def test_paper_chain_free_times_against_exact_modal_solution(deploy_bin):
    p = W.load_params()
    t1 = p["paper_chain"]["single_unit_time_s"]
    for n in range(1, 7):
        j = deploy_json(deploy_bin, "paper-chain", n, lock=False)
        exact = W.chain_modal_first_zero(n, t1)
        for u, te in zip(j["units"], exact):
            assert abs(u["lock_time_s"] - te) < 1e-9, (n, u, te)
            assert u["lock_state"] == "UNLOCKED"


def test_paper_printed_times(deploy_bin):
    """Paper 3.2, "from the free end to the fixed end"; our index 1 is the root."""
    j2 = deploy_json(deploy_bin, "paper-chain", 2, lock=False)
    j3 = deploy_json(deploy_bin, "paper-chain", 3, lock=False)
    t2 = [u["lock_time_s"] for u in j2["units"]][::-1]  # tip first, as printed
    t3 = [u["lock_time_s"] for u in j3["units"]][::-1]
    for got, printed in zip(t2, [0.1916, 0.2640]):
        assert abs(got - printed) / printed < 0.01, (t2, printed)
    for got, printed in zip(t3[:2], [0.1916, 0.3029]):
        assert abs(got - printed) / printed < 0.01, (t3, printed)
    # the printed 0.3960 s is not reproduced; 0.3690 s (digits transposed) is (crate docs)
    assert abs(t3[2] - 0.3960) / 0.3960 > 0.05
    assert abs(t3[2] - 0.3690) / 0.3690 < 0.001
    one = deploy_json(deploy_bin, "paper-chain", 1, lock=False)
    assert abs(one["units"][0]["lock_time_s"] - 0.1570) < 1e-9


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("n", [1, 2, 3, 5])
@pytest.mark.parametrize("lock", [True, False], ids=["lock", "no-lock"])
def test_against_solve_ivp(deploy_bin, model, n, lock):
    """Same equations, same tolerances, same events, integrated by scipy: lock (or first
    equilibrium) times within 1e-6 s, lock energies within 1e-6 relative, same lock states."""
    p = W.load_params()
    j = deploy_json(deploy_bin, model, n, lock=lock)
    ref = W.simulate(p, model, n, lock=lock)
    assert [u["index"] for u in j["units"]] == list(range(1, n + 1))
    for i, u in enumerate(j["units"]):
        assert abs(u["lock_time_s"] - ref.lock_time[i]) < 1e-6, (i + 1, u, ref.lock_time[i])
        assert abs(u["lock_kinetic_energy_j"] - ref.lock_energy[i]) <= 1e-6 * ref.lock_energy[i], (i + 1, u, ref.lock_energy[i])
        assert u["lock_state"] == ref.lock_state[i]
    if all(x is not None for x in ref.lock_time):
        assert abs(j["fully_deployed_time_s"] - max(ref.lock_time)) < 1e-6


@pytest.mark.parametrize("n", [2, 3])
def test_coupled_against_independent_derivation(deploy_bin, n):
    """The coupled model's mass matrix rebuilt from the positions of every rib and rod (complex-
    step Jacobians) and its velocity terms from finite differences of M: no algebra shared with
    the crate's M = G C G + diag(h) form."""
    p = W.load_params()
    j = deploy_json(deploy_bin, "coupled", n)
    ref = W.simulate(p, "coupled-bodies", n)
    for i, u in enumerate(j["units"]):
        assert abs(u["lock_time_s"] - ref.lock_time[i]) < 1e-6, (i + 1, u, ref.lock_time[i])
        assert abs(u["lock_kinetic_energy_j"] - ref.lock_energy[i]) <= 1e-6 * ref.lock_energy[i]


def test_coupled_without_fold_stop_against_independent_derivation(deploy_bin, tmp_path):
    cfg = write_config(tmp_path, {"simulation": {"fold_stop": False}})
    p = W.load_params({"simulation": {"fold_stop": False}})
    j = deploy_json(deploy_bin, "coupled", 3, config=cfg)
    ref = W.simulate(p, "coupled-bodies", 3)
    for i, u in enumerate(j["units"]):
        assert abs(u["lock_time_s"] - ref.lock_time[i]) < 1e-6, (i + 1, u, ref.lock_time[i])


def test_single_unit_energy_closed_form_and_threshold(deploy_bin, tmp_path):
    """One unit: the kinetic energy at theta = 0 is the potential energy at release,
    (3 k1 + 7 k s)(pi/2)^2 (eq. (18), (23)); the lock fails just above it and holds at it."""
    p = W.load_params()
    d = W.derive(p, "nonlinear", 1)
    e = d.big_k * (math.pi / 2) ** 2
    for model in ["nonlinear", "coupled"]:
        j = deploy_json(deploy_bin, model, 1)
        assert abs(j["units"][0]["lock_kinetic_energy_j"] - e) < 1e-9 * e
        for factor, want in [(1 - 1e-6, "LOCKED"), (1 + 1e-6, "LOCK_FAILED")]:
            cfg = write_config(tmp_path, {"lock": {"energy_absorption_j": e * factor}})
            jj = deploy_json(deploy_bin, model, 1, config=cfg)
            assert jj["units"][0]["lock_state"] == want, (model, factor)


def test_default_five_unit_wing_locks(deploy_bin):
    for model in ["nonlinear", "coupled"]:
        j = deploy_json(deploy_bin, model, 5)
        assert all(u["lock_state"] == "LOCKED" for u in j["units"]), j
        assert abs(j["span_deployed_m"] - 2.0) < 1e-12  # Table 1
        assert abs(j["span_folded_m"] - 2 * (0.28 + 5 * 0.066)) < 1e-12


def test_json_object_exactly_as_specified(deploy_bin):
    out = deploy(deploy_bin, "--units", 3, "--model", "coupled", "--json").stdout
    assert out.count("\n") == 1
    j = json.loads(out)
    assert list(j.keys()) == ["model", "units", "fully_deployed_time_s", "span_folded_m", "span_deployed_m"]
    for u in j["units"]:
        assert list(u.keys()) == ["index", "lock_time_s", "lock_state", "lock_kinetic_energy_j"]
    assert j["model"] == "coupled"


def test_csv_trajectory_against_solve_ivp(deploy_bin, tmp_path):
    """The CSV time series of one unit against scipy's dense solution of eq. (26)."""
    path = tmp_path / "one.csv"
    deploy(deploy_bin, "--units", 1, "--model", "nonlinear", "--no-lock", "--csv", path)
    p = W.load_params()
    d = W.derive(p, "nonlinear", 1)

    def rhs(_t, y):
        acc = W.accelerations(d, y[:1], y[1:], [0])
        return [y[1], acc[0]]

    with open(path) as f:
        rows = list(csv.DictReader(f))
    ts = np.array([float(r["t_s"]) for r in rows])
    sol = solve_ivp(rhs, (0, ts[-1]), [math.pi / 2, 0.0], rtol=1e-11, atol=1e-13, dense_output=True)
    th = np.array([float(r["theta_1_rad"]) for r in rows])
    rate = np.array([float(r["theta_rate_1_rad_s"]) for r in rows])
    ref = sol.sol(ts)
    assert np.max(np.abs(th - ref[0])) < 1e-7
    assert np.max(np.abs(rate - ref[1])) < 1e-5
    spacing = np.array([float(r["rib_spacing_1_m"]) for r in rows])
    assert np.allclose(spacing, 0.066 + 0.078 * np.cos(th), atol=1e-15, rtol=0)
    assert {r["phase"] for r in rows} == {"DEPLOYING"}


def test_svg_plot_is_valid_and_marks_locks(deploy_bin, tmp_path):
    path = tmp_path / "plot.svg"
    deploy(deploy_bin, "--units", 3, "--model", "coupled", "--plot", path)
    root = ET.parse(path).getroot()
    assert root.tag.endswith("svg")
    ns = "{http://www.w3.org/2000/svg}"
    wide = [e for e in root.iter(f"{ns}polyline") if e.get("stroke-width") == "2"]
    assert len(wide) == 2 * 3  # a line and a legend swatch per unit
    assert len(list(root.iter(f"{ns}circle"))) == 3  # one lock mark per unit
    texts = "".join(t.text or "" for t in root.iter(f"{ns}text"))
    assert "rod angle theta" in texts and "unit 1 (root)" in texts


def test_bad_config_names_file_line_and_field(deploy_bin, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("unit:\n  rod_mass_kg: 0.002\n  spring:\n    active_coils: -3\n")
    p = deploy(deploy_bin, "--units", 2, "--model", "coupled", "--config", path, check=False)
    assert p.returncode != 0
    assert f"{path}:4" in p.stderr and "unit.spring.active_coils" in p.stderr, p.stderr
    assert "panicked" not in p.stderr
    p = deploy(deploy_bin, "--units", 0, "--model", "coupled", check=False)
    assert p.returncode != 0 and "--units" in p.stderr and "panicked" not in p.stderr

"""StaticEquilibriumProblem wrapper, the CLI commands and ContactVisualizer hook."""

import numpy as np
import pytest

import binpick.cli as cli
from binpick.contact.results import SolveStatus
from binpick.errors import ScenarioError
from binpick.scene.contact_pair import contact_demo
from binpick.scene.static_equilibrium import (
    centres,
    max_penetration,
    poses_to_q,
    simulate_drift,
    solve_pile,
    sphere_pile,
    sphere_scenario,
    verify_equilibrium,
)


@pytest.fixture(scope="module")
def two_on_ground():
    pile = sphere_pile(sphere_scenario(2, 0.5, seed=1), container="ground")
    q0 = poses_to_q(pile, np.array([[0.0, 0.0, 0.06], [0.1, 0.0, 0.02]]))
    return pile, solve_pile(pile, q0)


def test_two_spheres_on_the_ground_forces_balance_gravity(two_on_ground):
    pile, result = two_on_ground
    assert result.status is SolveStatus.FEASIBLE and result.solver == "SNOPT"
    total = np.sum([w.F_Cb_W[3:] for w in result.wrenches], axis=0)
    weight = pile.masses.sum() * 9.81
    np.testing.assert_allclose(total, [0.0, 0.0, weight], atol=1e-4 * weight)
    np.testing.assert_allclose(centres(pile, result.q)[:, 2], pile.radii, atol=1e-4)
    assert max_penetration(pile, result.q) < 1e-4
    check, contacts = verify_equilibrium(pile, result.q)
    assert check.in_equilibrium and len(contacts) == 2


def test_resting_spheres_stay_put_in_simulation(two_on_ground):
    pile, result = two_on_ground
    drift = simulate_drift(pile, result.q, 0.3)
    assert not drift.blew_up and drift.max_displacement < 3e-3


def test_bad_equilibrium_arguments_raise():
    with pytest.raises(ScenarioError, match="mu"):
        sphere_scenario(2, -0.5)
    with pytest.raises(ScenarioError, match="spheres"):
        sphere_scenario(0, 0.5)
    pile = sphere_pile(sphere_scenario(1, 0.5), container="ground")
    with pytest.raises(ScenarioError, match="q0"):
        solve_pile(pile, np.zeros(3))
    with pytest.raises(ScenarioError, match="solver"):
        solve_pile(pile, poses_to_q(pile, np.array([[0, 0, 0.1]])), solver="gurobi")


def test_contact_demo_reports_point_and_hydroelastic_contact():
    point, _ = contact_demo(["sphere", "sphere"], "point", 0.005)
    assert point.num_point_pair_contacts() == 1
    assert np.isclose(point.point_pair_contact_info(0).point_pair().depth, 0.005)
    hydro, _ = contact_demo(["box", "sphere"], "hydroelastic", 0.005)
    assert hydro.num_hydroelastic_contacts() == 1
    assert hydro.hydroelastic_contact_info(0).contact_surface().total_area() > 0


def _run(argv, capsys):
    code = cli.main(argv)
    return code, capsys.readouterr()


def test_cli_commands_print_results_headless(capsys, monkeypatch):
    code, out = _run(["wrench", "--mu", "0.4"], capsys)
    assert code == 0 and "two soft fingers" in out.out and "force closure True" in out.out
    code, out = _run(["contact", "--shapes", "box", "sphere"], capsys)
    assert code == 0 and "hydroelastic patch" in out.out
    code, out = _run(["equilibrium", "--spheres", "2", "--container", "ground",
                      "--drift-time", "0.1"], capsys)
    assert code == 0 and "feasible" in out.out and "independent check" in out.out


def test_cli_with_meshcat_does_not_block(capsys, tmp_path):
    html = tmp_path / "wrench.html"
    code, out = _run(["wrench", "--meshcat", "--record", str(html)], capsys)
    assert code == 0 and html.stat().st_size > 1000
    code, out = _run(["contact", "--shapes", "sphere", "box", "--model", "point", "--meshcat"],
                     capsys)
    assert code == 0 and "point contact" in out.out

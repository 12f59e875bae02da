"""The flowdata API checks its arguments as the command line does (issue 20, item 6): bad
bodies, overlapping scenes, viscosities, flags and resolutions are refused with a
ValueError naming the parameter, before any solve; the public names all exist."""

import math

import numpy as np
import pytest

import flowdata
from flowdata import FINE, StraightVessel, solve_curved, solve_scene, solve_vessel
from flowdata.bie.geometry import circle_body, clustered_circle_body
from flowdata.bie.shapes import ellipse_body
from flowdata.vessels.scene import MIN_GAP, min_gap

VESSEL = StraightVessel(10.0, 1000.0)


def circle(x, y, r=1.0, N=64):
    return circle_body((x, y), r, N)


@pytest.mark.parametrize("bodies, match", [
    # crossing circles: every node of each lies outside the other (the sampled distance
    # between the curves was 0.012 um, above the 0.001 um limit: the scene was solved)
    ([circle(0.0, 0.0), circle(0.5, 0.0)], r"bodies 0 and 1 overlap \(0.5 um deep\)"),
    ([circle(0.0, 0.0, 2.0), circle(0.1, 0.0, 0.5)], "bodies 0 and 1 overlap"),  # nested
    ([circle(0.0, 0.0), circle(0.0, 0.0)], "bodies 0 and 1 overlap"),  # the same circle
    ([circle(0.0, 0.0), circle(2.0005, 0.0)], "bodies 0 and 1 are 0.0005 um apart"),
    ([circle(0.0, 0.0), ellipse_body((0.0, 1.5), 2.0, 1.0, 0.3, 64)], "bodies 0 and 1 overlap"),
    ([circle(0.0, 4.5)], r"body 0 crosses a wall \(0.5 um beyond it\)"),
    ([circle(0.0, 3.9995)], "body 0 is 0.0005 um from a wall"),
])
def test_solve_scene_refuses_overlapping_bodies_naming_them(bodies, match):
    with pytest.raises(ValueError, match=match):
        solve_scene(bodies, VESSEL)
    assert min_gap(bodies, VESSEL.d) < MIN_GAP


def test_min_gap_is_the_distance_of_separate_bodies():
    a, b = circle(0.0, 0.0), circle(3.0, 0.0)
    assert min_gap([a, b]) == pytest.approx(1.0, abs=1e-3)
    assert min_gap([circle(0.0, 0.0), circle(0.5, 0.0)]) == pytest.approx(-0.5, abs=1e-3)


@pytest.mark.parametrize("kwargs, match", [
    (dict(bodies=[]), "bodies must hold at least one body"),
    (dict(bodies=None), "bodies must be a sequence of Body"),
    (dict(bodies=[circle(0.0, 0.0), "a circle"]), r"bodies\[1\] must be a"),
    (dict(vessel=(10.0, 1000.0)), "vessel must be a StraightVessel"),
    (dict(mu=0.0), "mu must be a viscosity"),
    (dict(mu=math.nan), "mu must be a finite number"),
    (dict(resolution="fine"), "resolution must be a flowdata.Resolution"),
    (dict(R0=-1.0), "R0 must be a finite number > 0"),
])
def test_solve_scene_checks_its_arguments(kwargs, match):
    args = dict(bodies=[circle(0.0, 1.0)], vessel=VESSEL) | kwargs
    with pytest.raises(ValueError, match=match):
        solve_scene(args.pop("bodies"), args.pop("vessel"), **args)


@pytest.mark.parametrize("d, u, match", [
    (-1.0, 1000.0, "d must be a vessel diameter > 0"), (0.0, 1.0, "d must be"),
    (math.inf, 1.0, "d must be a finite number"), (10.0, math.nan, "u must be a finite"),
    (10.0, 1e300, "u must be 0 or have"), ("10", 1.0, "d must be a finite number"),
])
def test_straight_vessel_checks_d_and_u(d, u, match):
    with pytest.raises(ValueError, match=match):
        StraightVessel(d, u)


@pytest.mark.parametrize("kwargs, match", [
    (dict(mu=0.0), r"mu must be a viscosity in \[1e-06, 1000\] Pa s"),  # was solved
    (dict(mu=-1e-3), "mu must be a viscosity"),
    (dict(free="no"), "free must be True or False"),  # was taken as true
    (dict(free=0), "free must be True or False"),
    (dict(resolution="fine"), "resolution must be a flowdata.Resolution"),  # AttributeError
    (dict(resolution=None), "resolution must be a flowdata.Resolution"),
    (dict(velocity=(1.0, 2.0)), "velocity must be 3 finite numbers"),
    (dict(velocity=(1.0, 2.0, math.nan)), "velocity must be finite"),
    (dict(R0=0.0), "R0 must be a finite number > 0"),
])
def test_solve_vessel_checks_its_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        solve_vessel(6.0, 1.0, 1000.0, **kwargs)


def test_solve_vessel_takes_numpy_flags_and_the_named_resolutions():
    assert solve_vessel(6.0, 1.0, 1000.0, free=np.True_).vx > 0
    with pytest.raises(ValueError, match="mu must"):  # FINE is a Resolution: mu still checked
        solve_vessel(6.0, 1.0, 1000.0, resolution=FINE, mu=0.0)


@pytest.mark.parametrize("args, kwargs, match", [
    (((0.0, 0.0), -1.0, 64), {}, "radius must be a finite number > 0"),  # was a circle
    (((0.0, 0.0), 0.0, 64), {}, "radius must be"),
    (((0.0, 0.0), math.nan, 64), {}, "radius must be"),
    (((0.0, 0.0), 1.0, 2), {}, r"N must be an even node count in \[8, 32768\]"),  # was taken
    (((0.0, 0.0), 1.0, 65), {}, "N must be an even node count"),
    (((0.0, 0.0), 1.0, 64.0), {}, "N must be an even node count"),
    (((0.0, math.nan), 1.0, 64), {}, "center must be finite"),
    (((0.0,), 1.0, 64), {}, "center must be 2 finite numbers"),
    (((0.0, 0.0), 1.0, 64), dict(free="no"), "free must be True or False"),
    (((0.0, 0.0), 1.0, 64), dict(velocity=(1.0,)), "velocity must be 3 finite numbers"),
])
def test_circle_body_checks_its_arguments(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        circle_body(*args, **kwargs)


def test_every_body_constructor_checks_the_shared_fields():
    with pytest.raises(ValueError, match="radius must be"):
        clustered_circle_body((0.0, 0.0), -1.0, 64, 0.0, 0.5)
    with pytest.raises(ValueError, match="N must be"):
        clustered_circle_body((0.0, 0.0), 1.0, 3, 0.0, 0.5)
    with pytest.raises(ValueError, match="free must be True or False"):
        ellipse_body((0.0, 0.0), 2.0, 1.0, 0.0, 64, free="yes")


@pytest.mark.parametrize("kwargs, match", [
    (dict(resolution="fine"), "resolution must be a flowdata.Resolution"),  # AttributeError
    (dict(vessel=3), "vessel must be a CurvedVessel"),  # AttributeError
    (dict(mu=0.0), "mu must be a viscosity"),  # was solved
    (dict(radius=-1.0), "radius must be"),
    (dict(h_bump=0.0), "h_bump must be"),
    (dict(empty_resolution="fine"), "empty_resolution must be an EmptyResolution"),
])
def test_solve_curved_checks_its_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        solve_curved(0.0, 0.0, **kwargs)


def test_every_public_name_exists():
    """Issue 20: ``flowdata.generate``, the stored set's pipeline (named in its sidecar as
    the generator), did not exist; every name of ``__all__`` resolves now."""
    from flowdata.datasets.generate import generate

    assert "generate" in flowdata.__all__ and flowdata.generate is generate
    assert [n for n in flowdata.__all__ if not hasattr(flowdata, n)] == []
    assert flowdata.load().meta["generator"] == "flowdata.generate"


@pytest.mark.parametrize("call, name", [
    (lambda: flowdata.load(3), "path"),
    (lambda: flowdata.load(""), "path"),
    (lambda: flowdata.load_sensitivities(3.0), "path"),
    (lambda: flowdata.load_sensitivities(None, samples_path=[]), "samples_path"),
    (lambda: flowdata.read_scenario("ellipse", 3), "folder"),
    (lambda: flowdata.read_scenario("ellipse", b"x"), "folder"),
])
def test_the_readers_name_a_path_that_is_not_one(call, name):
    """Issue 20: a number given as a path raised pathlib's TypeError, naming no parameter."""
    with pytest.raises(ValueError, match=rf"^{name} must be a file or folder path"):
        call()


def test_an_unknown_scenario_names_the_stored_ones(tmp_path):
    """Issue 20: ``read_scenario('nope')`` told the user to run ``flowdata scenario nope``,
    which is no scenario; the message lists what the folder holds."""
    from flowdata.datasets.scenarios.store import ScenarioError

    with pytest.raises(ScenarioError, match=r"'nope' is not stored in .* \(stored there: "
                       r"cells, curved, ellipse, group, locomotion\)"):
        flowdata.read_scenario("nope")
    with pytest.raises(ScenarioError, match=r"stored there: none"):
        flowdata.read_scenario("ellipse", tmp_path)

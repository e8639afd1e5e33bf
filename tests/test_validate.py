"""flexarm against Exudyn (an independent engine: ANCF cables, generalised-alpha).

The tolerances are the tracker's.  A case that fails because of flexarm's model is a
strict xfail with the measured numbers, so that it flips when the model is fixed.
Exudyn's own convergence (elements and step halved once) was checked for every case
(docs/validation.md, "Against Exudyn").
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flexarm.studies.validate import ExudynSettings, exudyn_missing

MISSING = exudyn_missing()
needs_exudyn = pytest.mark.skipif(MISSING is not None, reason=MISSING or "")

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

KRB = """
[arm]
name = "krb"
stiffening = true
[[arm.links]]
name = "beam"
length = 10.0
material = {{ E = 7e10, density = 3000.0 }}
# A = 4e-4 m^2, I = 2e-7 m^4: EI = 14000 N m^2, rhoA = 1.2 kg/m, EA = 2.8e7 N
section = {{ shape = "rectangle", height = 0.005163977794943222, width = 0.07745966692414834 }}
flexible = true
modes = 4
[initial]
q_deg = [0.0]
[task]
kind = "spinup"
rate_deg_s = {rate}
duration = 15.0
hold = 10.0
[simulation]
dt = 1e-3
scheme = "rk4"
"""


def _compare(text: str, settings: ExudynSettings, overrides=()):
    import tomllib

    from flexarm.config import apply_overrides, from_dict
    from flexarm.runner import run_config
    from flexarm.studies.validate import compare, motion_of_config

    config = from_dict(apply_overrides(tomllib.loads(text), list(overrides)))
    result = run_config(config)
    motion, motion_end = motion_of_config(config)
    return compare(config, result, motion, motion_end, settings, converge=False)


def _err(c, link, metric, quantity="tip_w"):
    return abs(c.row(link, quantity, metric)["rel_error"])


def test_missing_exudyn_is_reported_with_the_install_command(monkeypatch):
    """Without Exudyn the reason names the extra to install (never a silent pass)."""
    import builtins

    real = builtins.__import__

    def fake(name, *args, **kwargs):
        if name == "exudyn" or name.startswith("exudyn."):
            raise ImportError("No module named 'exudyn'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake)
    reason = exudyn_missing()
    assert reason is not None and 'pip install "flexarm[validate]"' in reason


def test_metrics_of_a_known_signal():
    """Peak, free amplitude (half peak-to-peak) and frequency of a decaying sinusoid."""
    from flexarm.studies.validate import signal_metrics

    t = np.arange(0.0, 6.0, 1e-3)
    x = np.where(t < 1.0, 0.05 * t, 0.01 * np.sin(2 * np.pi * 4.1 * (t - 1.0)) + 0.05)
    m = signal_metrics(t, x, 1.0)
    assert m["peak"] == pytest.approx(0.06, rel=1e-3)
    assert m["free_amplitude"] == pytest.approx(0.01, rel=1e-4)
    assert m["frequency"] == pytest.approx(4.1, rel=1e-4)


PAPER_LINK3 = [
    "arm.links[2].damping_ratio=0.0",
    "arm.links[2].modes=4",
    'task={kind="joint", q_goal_deg=[75.0, -150.0, 120.0], duration=0.5, hold=2.0}',
    'strategy={name="pseudoinverse"}',
    "simulation.dt=5e-4",
    'simulation.scheme="rk4"',
    "simulation.t_end=2.5",
]


@needs_exudyn
@pytest.mark.slow
def test_paper_link3_under_a_quintic_matches_exudyn():
    """Link 3 of the paper, joint 3 turned 60 deg in 0.5 s: peak 1 %, free 2 %, freq 0.1 %."""
    c = _compare((EXAMPLES / "paper.toml").read_text(), ExudynSettings(8, 1e-3), PAPER_LINK3)
    assert c.row("link3", "tip_w", "peak")["exudyn"] > 0.02  # several centimetres
    assert _err(c, "link3", "peak") < 0.01
    assert _err(c, "link3", "free_amplitude") < 0.02
    assert _err(c, "link3", "frequency") < 0.001


@needs_exudyn
@pytest.mark.slow
@pytest.mark.parametrize("omega_s", [4.0, 6.0, 10.0])
def test_krb_spinup_matches_exudyn(omega_s):
    """KRB spin-up to omega_s in 15 s, 10 s at constant rate: peak 1 %, late amplitude 3 %.

    Measured (docs/method.md, "Consistent truncation"): peak +0.05, +0.09, +0.18 %, late
    amplitude -0.06, -0.25, -1.3 % at 4, 6, 10 rad/s.  The earlier model (the shortening kept
    to all orders in the kinetic energy only) was +4.96 % late at 6 rad/s.
    """
    c = _compare(KRB.format(rate=math.degrees(omega_s)), ExudynSettings(16, 2.5e-3))
    assert _err(c, "beam", "peak") < 0.01
    assert _err(c, "beam", "free_amplitude") < 0.03


FOUR_LINK = [
    "arm.links[1].damping_ratio=0.0",
    "arm.links[3].damping_ratio=0.0",
    'task={kind="joint", q_goal_deg=[90.0, -65.0, -25.0, 0.0], duration=0.8, hold=1.5}',
    "simulation.dt=5e-4",
    'simulation.scheme="rk4"',
]


@needs_exudyn
@pytest.mark.slow
def test_two_flexible_links_one_in_the_middle_match_exudyn():
    """four_link.toml under a joint quintic: both tips 2 % on peak and free, EE 0.5 mm.

    Link 2 carries links 3-4: its default (``auto``) modes are clamped-loaded.  With two
    clamped-free modes this case measured free amplitudes -27 % and frequency +4.3 %
    (docs/method.md, "Which modes converge").
    """
    c = _compare((EXAMPLES / "four_link.toml").read_text(), ExudynSettings(8, 1e-3), FOUR_LINK)
    for link in ("link2", "link4"):
        assert _err(c, link, "peak") < 0.02
        assert _err(c, link, "free_amplitude") < 0.02
    assert c.ee_max_deviation < 5e-4


def test_a_link_name_is_made_safe_before_it_names_a_file():
    """A link named ``arm/forearm`` (or ``..``) wrote under a directory that does not exist."""
    from flexarm.studies.validate import file_stem

    assert file_stem("arm/forearm", 0) == "arm_forearm"
    assert file_stem("../../etc", 1) == "etc"
    assert file_stem("///", 2) == "link3"
    assert file_stem("link2", 1) == "link2"


@needs_exudyn
@pytest.mark.parametrize(
    ("example", "overrides"),
    [
        ("paper.toml", [*PAPER_LINK3, "arm.payload={mass=0.02}"]),  # the default: inertia 0
        ("four_link.toml", [*FOUR_LINK, "arm.links[1].hub_mass=0.3", "arm.links[1].hub_inertia=0"]),
    ],
)
def test_a_point_mass_on_a_flexible_link_validates(example, overrides):
    """A payload or hub without inertia on a flexible link is pinned, not clamped, in Exudyn.

    It crashed: a GenericJoint needs rigid markers, and a point mass's node has none.
    """
    text = (EXAMPLES / example).read_text()
    c = _compare(text, ExudynSettings(8, 1e-3), [*overrides, "simulation.t_end=0.6"])
    assert c.ee_max_deviation < 5e-4


@pytest.mark.slow
@needs_exudyn
def test_a_damped_run_is_validated_beside_its_undamped_model_check(tmp_path):
    """Damping models differ (modal against stiffness-proportional): the report says so and
    gives the undamped comparison beside the damped one."""
    from flexarm.studies.validate import validate

    overrides = [o for o in PAPER_LINK3 if "damping_ratio" not in o]
    overrides += ["arm.links[2].damping_ratio=0.02", "simulation.t_end=0.8"]
    c = validate(EXAMPLES / "paper.toml", out=tmp_path, converge=False, overrides=overrides)
    assert c.damped and c.undamped is not None and not c.undamped.damped
    text = (tmp_path / "validate.md").read_text()
    assert "The damping models differ" in text and "### Without damping" in text
    # the undamped model check agrees at least as well on the free amplitude
    damped = abs(c.row("link3", "tip_w", "free_amplitude")["rel_error"])
    plain = abs(c.undamped.row("link3", "tip_w", "free_amplitude")["rel_error"])
    assert plain <= damped + 0.01


def test_a_result_whose_stored_model_is_another_arm_is_refused(tmp_path):
    """It raised an IndexError deep in the comparison; now one message naming both shapes."""
    import flexarm
    from flexarm.config import dumps
    from flexarm.exceptions import FlexarmError
    from flexarm.results import Result
    from flexarm.studies.validate import load_run

    paper = flexarm.load(EXAMPLES / "paper.toml")
    four = flexarm.load(EXAMPLES / "four_link.toml")
    d = flexarm.config.to_dict(paper)
    d["simulation"]["t_end"] = 0.05
    d["strategy"] = {"name": "pseudoinverse"}
    r = flexarm.run(flexarm.config.from_dict(d))
    r.annotate(config_toml=dumps(four))  # the stored model file of another arm
    path = r.save(tmp_path, "mixed")["nc"]
    assert Result.load(path).attrs["config_toml"].startswith(dumps(four)[:20])
    with pytest.raises(FlexarmError, match="belongs to another arm"):
        load_run(path)

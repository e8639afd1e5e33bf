"""URDF in (``flexarm.urdf``): a planar URDF chain as a model file, checked against Pinocchio.

The URDF here has what real descriptions have and flexarm's model does not state directly:
joint frames rotated about the axis (so the URDF's zero is not flexarm's), offsets along the
axis, full inertia tensors with products of inertia, a centre of mass beyond a link's middle,
a motor fixed to a link by a fixed joint, a tool frame, and joints turning about y, so that
gravity acts in the plane.  The imported rigid arm's mass matrix, velocity terms and gravity
forces are Pinocchio's (CRBA and RNEA on the same file) to 1e-10 at random states.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import flexarm
from flexarm.cli import app
from flexarm.config import dumps, loads
from flexarm.dynamics import dynamics
from flexarm.exceptions import FlexarmWarning, InvalidConfig
from flexarm.urdf import NAMESPACE, import_urdf

pytest.importorskip("yourdfpy")


def _inertia(ixx, iyy, izz, ixy=0.0, ixz=0.0, iyz=0.0) -> str:  # noqa: ANN001
    return f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="{ixz}" iyz="{iyz}"/>'


def robot(beam: str = "", extra: str = "", axis3: str = "0 1 0", tool: bool = True) -> str:
    """A planar three-joint arm turning about y (the x-z plane), as URDF text."""
    tool_xml = (
        '<link name="tool0"/><joint name="tool_joint" type="fixed"><parent link="link3"/>'
        '<child link="tool0"/><origin xyz="0.4 0 0" rpy="0 0 0"/></joint>'
        if tool
        else ""
    )
    return f"""<?xml version="1.0"?>
<robot name="planar3" xmlns:flexarm="{NAMESPACE}">
  <link name="base_link">
    <inertial><mass value="5"/><origin xyz="0 0 0.05"/>{_inertia(0.1, 0.1, 0.1)}</inertial>
  </link>
  <link name="link1">
    <inertial><mass value="2.0"/><origin xyz="0.3 0.02 0"/>
      {_inertia(0.004, 0.09, 0.091, 0.001, 0.0005, 0.0002)}</inertial>
  </link>
  <link name="motor2">
    <inertial><mass value="0.8"/><origin xyz="0 0 0"/>{_inertia(0.001, 0.002, 0.0015)}</inertial>
  </link>
  <link name="link2">
    <inertial><mass value="1.5"/><origin xyz="0.35 0 0"/>
      {_inertia(0.002, 0.08, 0.081, 0, 0.0003, 0)}</inertial>
  </link>
  <link name="link3">
    {beam}
    <inertial><mass value="0.6"/><origin xyz="0.2 0 0"/>{_inertia(0.0005, 0.009, 0.009)}</inertial>
  </link>
  {tool_xml}
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.1" rpy="0 -0.3 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" velocity="3" effort="80"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.5 0.05 0" rpy="0 0.7 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" velocity="4" effort="40"/>
  </joint>
  <joint name="motor_mount" type="fixed">
    <parent link="link2"/><child link="motor2"/><origin xyz="0.6 0 0"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0.6 0 0" rpy="0 -0.2 0"/><axis xyz="{axis3}"/>
    <limit lower="-3" upper="3" velocity="6" effort="10"/>
  </joint>
  {extra}
</robot>
"""


@pytest.fixture
def urdf(tmp_path: Path) -> Path:
    path = tmp_path / "planar3.urdf"
    path.write_text(robot())
    return path


def test_the_arm_is_read_as_a_planar_chain(urdf):
    cfg = import_urdf(urdf)
    arm = cfg.arm
    assert arm.name == "planar3" and arm.joint_names == ("shoulder", "elbow", "wrist")
    assert [link.name for link in arm.links] == ["link1", "link2", "link3"]
    assert [link.length for link in arm.links] == pytest.approx([0.5, 0.6, 0.4], abs=1e-12)
    # joint frames turned about y (the plane's normal) by -0.3, 0.7, -0.2: the links' angles
    # at the URDF's zero, which flexarm counts from
    offsets = [-0.3, 0.7, -0.2]
    assert arm.joint_offsets == pytest.approx(offsets, abs=1e-12)
    assert cfg.initial.q == pytest.approx(offsets, abs=1e-12)
    # the plane: x = world x, y = y x x = world -z (a positive angle about y turns x to -z)
    assert arm.gravity == pytest.approx((0.0, 9.81), abs=1e-12)
    lim = cfg.limits
    assert lim.q_min == pytest.approx([-2.5 - 0.3, -2.8 + 0.7, -3 - 0.2])
    assert lim.qd == (3.0, 4.0, 6.0) and lim.tau == (80.0, 40.0, 10.0)
    # the motor fixed to link 2 at the wrist is a point mass at joint 3 (with link 3's mass
    # split by its centre of mass)
    mass = sum(link.mass + link.hub_mass for link in arm.links) + arm.payload.mass
    assert mass == pytest.approx(2.0 + 1.5 + 0.8 + 0.6, rel=1e-12)
    assert loads(dumps(cfg)) == cfg  # it is a model file


def _pin_terms(text: str, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(text)
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    nle = pin.nonLinearEffects(model, data, q, v).copy()
    return M, nle - g, g


def test_the_rigid_dynamics_are_pinocchios(urdf):
    """M, the velocity terms and the gravity forces of eq. (4) at 20 random states, against
    Pinocchio's CRBA and RNEA on the same URDF (q_urdf = q - offset): to 1e-10."""
    cfg = import_urdf(urdf)
    model = flexarm.build(cfg).model
    offsets = np.asarray(cfg.arm.joint_offsets)
    rng = np.random.default_rng(7)
    text = urdf.read_text()
    worst = 0.0
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, 3)
        v = rng.uniform(-3, 3, 3)
        M, h, g = dynamics(model, q + offsets, v)
        Mp, hp, gp = _pin_terms(text, q, v)
        for ours, theirs in ((M, Mp), (h, hp), (g, -gp)):
            err = float(np.max(np.abs(ours - theirs)))
            worst = max(worst, err / max(1.0, float(np.max(np.abs(theirs)))))
    assert worst < 1e-10, worst


def test_a_flexible_link_takes_its_beam_from_the_extension_element(tmp_path):
    beam = (
        '<flexarm:beam shape="rectangle" height="0.05" width="0.005" material="aluminium" '
        'modes="3" damping_ratio="0.01"/>'
    )
    path = tmp_path / "flex.urdf"
    path.write_text(robot(beam=beam))
    with pytest.warns(FlexarmWarning, match="beam's mass 0.27 kg replaces the URDF's 0.6 kg"):
        cfg = import_urdf(path, flexible={"link3": None})
    link = cfg.arm.links[2]
    assert link.flexible and link.modes == 3 and link.damping_ratio == 0.01
    assert link.section.shape == "rectangle" and link.material.name == "aluminium"
    with pytest.warns(FlexarmWarning):
        assert import_urdf(path, flexible={"link3": 1}).arm.links[2].modes == 1
    assert loads(dumps(cfg)) == cfg


@pytest.mark.parametrize(
    ("kwargs", "flex", "needle"),
    [
        ({"axis3": "0 0 1"}, None, "joint 'wrist' turns about .* not parallel .* spatial arm"),
        ({"axis3": "0 -1 0"}, None, "joint 'wrist' turns about .* opposite to the first"),
        (
            {"extra": '<link name="slide"/><joint name="slider" type="prismatic"><parent '
             'link="link3"/><child link="slide"/><axis xyz="1 0 0"/><limit lower="0" '
             'upper="1" effort="1" velocity="1"/></joint>', "tool": False},
            None,
            "joint 'slider' is prismatic",
        ),
        (
            {"extra": '<link name="side"/><joint name="side_joint" type="revolute"><parent '
             'link="link1"/><child link="side"/><axis xyz="0 1 0"/><limit lower="0" '
             'upper="1" effort="1" velocity="1"/></joint>'},
            None,
            "joint 'side_joint' branches off the chain to 'tool0'",
        ),
        ({}, {"link3": 2}, "link 'link3' is flexible but has no <flexarm:beam>"),
        ({}, {"nolink": 2}, "names links \\['nolink'\\]"),
    ],
)  # fmt: skip
def test_what_flexarm_cannot_model_is_refused_with_the_joint_named(tmp_path, kwargs, flex, needle):
    path = tmp_path / "bad.urdf"
    path.write_text(robot(**kwargs))
    with pytest.raises(InvalidConfig, match=needle):
        import_urdf(path, flexible=flex)


def test_a_spatial_urdf_is_pointed_to_the_spatial_run_not_refused_for_its_beams():
    """The 7-DoF example (its beams carry the spatial attributes poisson and torsion_modes):
    the command names the first joint off the plane and the spatial command, not an attribute
    of a beam that a spatial arm reads."""
    seven = Path(__file__).resolve().parents[1] / "examples" / "seven_dof.urdf"
    res = CliRunner().invoke(app, ["import-urdf", str(seven), "--flexible", "link3:1"])
    assert res.exit_code != 0
    text = " ".join(res.output.split())
    assert "joint 'joint2' turns about [0.0, 1.0, 0.0], not parallel" in text, text
    assert f"flexarm spatial-run {seven}" in text and "unknown attributes" not in text


def test_a_centre_of_mass_off_the_link_or_too_compact_is_refused(tmp_path):
    text = robot().replace('<origin xyz="0.35 0 0"/>', '<origin xyz="0.35 0 0.03"/>')
    (tmp_path / "off.urdf").write_text(text)
    with pytest.raises(InvalidConfig, match="link 'link2' has its centre of mass 0.0195652 m off"):
        import_urdf(tmp_path / "off.urdf")
    compact = robot().replace(_inertia(0.0005, 0.009, 0.009), _inertia(0.0001, 0.001, 0.001))
    (tmp_path / "compact.urdf").write_text(compact)
    with pytest.raises(InvalidConfig, match="link 'link3': its inertia about the centre of mass"):
        import_urdf(tmp_path / "compact.urdf")


def test_import_urdf_command_writes_a_model_file_that_runs_and_exports(urdf, tmp_path):
    """URDF in, a line on the arm, a run, a trajectory out in the URDF's joint angles."""
    out = tmp_path / "arm.toml"
    res = CliRunner().invoke(app, ["import-urdf", str(urdf), "--out", str(out)])
    assert res.exit_code == 0, res.output
    cfg = flexarm.load(out)
    assert cfg.arm.joint_names == ("shoulder", "elbow", "wrist")
    res = CliRunner().invoke(app, ["import-urdf", str(urdf)])  # to stdout
    assert res.exit_code == 0 and loads(res.stdout) == cfg
    run_cfg = flexarm.config.from_dict(
        flexarm.config.apply_overrides(
            flexarm.to_dict(cfg),
            ["task.kind=joint", "task.q_goal_deg=[10,20,30]", "task.duration=0.8",
             "simulation.t_end=1.0"],
        )
    )  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexarmWarning)
        result = flexarm.run(run_cfg)
    assert result.status == "completed"
    from flexarm.studies.trajectory import from_result

    traj = from_result(result, 100.0)
    np.testing.assert_allclose(
        traj.positions[0], np.zeros(3), atol=1e-12
    )  # the URDF's zero: where the import put the arm
    bad = CliRunner().invoke(app, ["import-urdf", str(urdf), "--flexible", "link3:x"])
    assert bad.exit_code == 2 and "--flexible link3:x" in bad.output


def test_the_shipped_paper_arm_urdf_is_the_paper_arm():
    """examples/paper_arm.urdf imported with link 3 flexible: the mass matrix, velocity terms
    and gravity forces of eq. (4) and the stiffness equal those of examples/paper.toml's arm at
    random states (measured: 5.5e-16 relative)."""
    examples = Path(__file__).resolve().parents[1] / "examples"
    with warnings.catch_warnings():
        warnings.simplefilter("error", FlexarmWarning)  # its beam's mass is the URDF's
        cfg = import_urdf(examples / "paper_arm.urdf", flexible={"link3": None})
    ours = flexarm.build(cfg).model
    paper = flexarm.build(flexarm.load(examples / "paper.toml")).model
    np.testing.assert_array_equal(ours.K, paper.K)
    rng = np.random.default_rng(1)
    for _ in range(20):
        psi = np.concatenate((rng.uniform(-3, 3, 3), rng.uniform(-0.03, 0.03, 2)))
        psid = rng.uniform(-2, 2, 5)
        for a, b in zip(dynamics(ours, psi, psid), dynamics(paper, psi, psid), strict=True):
            assert np.max(np.abs(a - b)) <= 1e-12 * max(1.0, float(np.max(np.abs(b))))
    assert cfg.limits.tau == (60.0, 30.0, 5.0)


def test_a_file_that_is_not_xml_is_refused(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="x"><link name="a"/> <!-- a -- b --></robot>')
    with pytest.raises(InvalidConfig, match="bad.urdf: not well-formed XML"):
        import_urdf(bad)
    with pytest.raises(InvalidConfig, match="no such file"):
        import_urdf(tmp_path / "none.urdf")

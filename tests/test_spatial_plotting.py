"""3-D figures of spatial arms (``flexarm.spatial.plotting``).

The centreline sampler against the chain's own kinematics (every joint, every beam tip), the
exaggeration (linear in each beam's frame, the undeformed pose untouched), a beam's shape
against the closed-form clamped-free mode; the figures' axes, labels, titles and box; the GIF's
frames and its atomic write; bad input.  Plain numpy: no compiled kernel; motions are synthetic
(joints moving sinusoidally, modal coordinates decaying), nothing is simulated.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flexarm.beam import S_at
from flexarm.exceptions import InvalidConfig
from flexarm.spatial import Beam, RigidBody, SpatialArm
from flexarm.spatial import dynamics as sd
from flexarm.spatial import plotting as sp

ROOT = Path(__file__).resolve().parents[1]
SEVEN = ROOT / "examples" / "seven_dof.urdf"


def _soft_arm() -> SpatialArm:
    """Three joints (z, y, x axes), a flexible middle body (2 + 2 bending, 1 torsion mode)
    followed by an offset, so that the beam's tip and the next joint differ."""
    beam = Beam.clamped_free(0.5, 0.4, EIy=6.0, EIz=3.0, GJ=4.0, rhoIp=2e-4, n_bend=2,
                             n_torsion=1)  # fmt: skip
    I1 = np.diag([0.01, 0.012, 0.008])
    return SpatialArm(
        axes=np.array([[0, 0, 1.0], [0, 1.0, 0], [1.0, 0, 0]]),
        R0=np.array([np.eye(3), np.eye(3), np.eye(3)]),
        p0=np.array([[0, 0, 0.1], [0.05, 0, 0.2], [0.04, 0.02, 0.03]]),
        bodies=(RigidBody(1.0, np.zeros(3), I1),) * 3,
        beams=(None, beam, None),
        tip=np.array([0.12, 0.0, 0.03]),
    )


def _planar(name: str) -> SpatialArm:
    import flexarm.config as cfg
    from flexarm.spatial import from_planar

    return from_planar(cfg.load(ROOT / "examples" / f"{name}.toml"))


@pytest.fixture(scope="module")
def arms() -> dict[str, SpatialArm]:
    """Flexible arms: the soft 3-joint arm, the planar four-link arm, the 7-DoF URDF's."""
    out = {"soft": _soft_arm(), "four_link": _planar("four_link")}
    try:
        from flexarm.spatial.urdf import import_spatial_urdf

        out["seven"] = import_spatial_urdf(SEVEN, flexible={"link3": None, "link5": None})
    except ImportError:  # pragma: no cover - yourdfpy is an optional dependency
        pass
    return out


def _psi(arm: SpatialArm, rng: np.random.Generator, scale: float = 0.01) -> np.ndarray:
    return np.concatenate(
        [rng.uniform(-math.pi, math.pi, arm.n_q), scale * rng.normal(size=arm.n_f)]
    )


def _history(arm: SpatialArm, n_t: int = 25, t_end: float = 1.0):
    """Joints swinging sinusoidally, modal coordinates ringing down: (time, psi history)."""
    t = np.linspace(0.0, t_end, n_t)
    j = np.arange(arm.n_q)
    q = 0.4 * np.sin(2 * math.pi * 0.7 * t[:, None] + j[None, :]) + 0.2 * j[None, :]
    m = np.arange(arm.n_f)
    d = 0.01 * np.exp(-2 * t[:, None]) * np.cos(2 * math.pi * 4 * t[:, None] + m[None, :])
    return t, np.hstack([q, d])


# --------------------------------------------------------------------------- the centrelines
def test_a_rigid_arms_centreline_runs_through_every_joint(arms):
    """Each rigid body is the segment from its joint to the next (the tip for the last); the
    polyline starts at the base origin and passes through every joint origin of
    forward_kinematics, in order, and ends at the tip."""
    rng = np.random.default_rng(3)
    for name, flex in arms.items():
        arm = flex.rigid()
        for _ in range(5):
            psi = _psi(arm, rng)
            kin = sd.forward_kinematics(arm, psi)
            c = sp.centrelines(arm, psi)
            joints = kin.body[:, :3, 3]
            assert np.allclose(c.joints, joints, rtol=0, atol=1e-14), name
            assert all(b is None for b in c.beams)
            for i, body in enumerate(c.bodies):
                end = kin.tip if i + 1 == arm.n_q else joints[i + 1]
                assert body.shape == (2, 3)
                np.testing.assert_allclose(body[0], joints[i], rtol=0, atol=1e-14)
                np.testing.assert_allclose(body[1], end, rtol=0, atol=1e-14)
            line = c.polyline()
            np.testing.assert_array_equal(line[0], np.zeros(3))
            np.testing.assert_allclose(line[-1], kin.tip, rtol=0, atol=1e-14)
            hits = [int(np.argmin(np.linalg.norm(line - p, axis=1))) for p in joints]
            assert all(
                np.linalg.norm(line[h] - p) < 1e-14 for h, p in zip(hits, joints, strict=True)
            )
            assert hits == sorted(hits)
            # the joint axes in the base frame: R_B a
            axes = np.einsum("nij,nj->ni", kin.body[:, :3, :3], arm.axes)
            np.testing.assert_allclose(c.axes, axes, rtol=0, atol=1e-14)


def test_a_beams_last_sample_is_the_distal_frames_origin(arms):
    """At exaggeration 1 a flexible body's last beam sample is the deflected tip of
    forward_kinematics (to 1e-12), its first the joint; at k, the tip of the kinematics at
    [q; k delta]; the body then runs to the next joint."""
    rng = np.random.default_rng(5)
    for name, arm in arms.items():
        flexible = [i for i, b in enumerate(arm.beams) if b is not None]
        assert flexible, name
        for _ in range(5):
            psi = _psi(arm, rng, scale=0.02)
            for k in (1.0, 7.5):
                c = sp.centrelines(arm, psi, exaggeration=k, n_points=12)
                shown = psi.copy()
                shown[arm.n_q :] *= k
                kin = sd.forward_kinematics(arm, shown)
                for i in flexible:
                    beam = c.beams[i]
                    assert beam is not None and beam.shape == (12, 3)
                    np.testing.assert_allclose(beam[0], kin.body[i, :3, 3], rtol=0, atol=1e-12)
                    np.testing.assert_allclose(beam[-1], kin.distal[i, :3, 3], rtol=0, atol=1e-12)
                    end = kin.tip if i + 1 == arm.n_q else kin.body[i + 1, :3, 3]
                    np.testing.assert_allclose(c.bodies[i][-1], end, rtol=0, atol=1e-12)
                    np.testing.assert_array_equal(c.bodies[i][:-1], beam)
                np.testing.assert_allclose(c.tip, kin.tip, rtol=0, atol=1e-12)


def test_the_exaggeration_scales_each_beams_deflection_and_keeps_the_rigid_pose(arms):
    """In each beam's body frame the samples are [x, k v, k w]: the deflection at k is k times
    that at 1 (to 1e-12 relative); k = 0 is the pose with delta = 0; the first flexible body's
    joint does not move with k, so its world deflection from the undeformed line is k times
    (its foreshortening, quadratic in k, aside)."""
    rng = np.random.default_rng(8)
    for name, arm in arms.items():
        first = next(i for i, b in enumerate(arm.beams) if b is not None)
        for _ in range(3):
            psi = _psi(arm, rng, scale=0.02)
            zero = psi.copy()
            zero[arm.n_q :] = 0.0
            c0 = sp.centrelines(arm, psi, exaggeration=0.0)
            cz = sp.centrelines(arm, zero)
            for a, b in zip(c0.bodies, cz.bodies, strict=True):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-14)
            local = {}
            for k in (1.0, 4.0, 50.0):
                shown = psi.copy()
                shown[arm.n_q :] *= k
                kin = sd.forward_kinematics(arm, shown)
                c = sp.centrelines(arm, psi, exaggeration=k)
                for i, beam in enumerate(arm.beams):
                    if beam is None:
                        continue
                    pts = c.beams[i]
                    R, o = kin.body[i, :3, :3], kin.body[i, :3, 3]
                    loc = (pts - o) @ R  # R^T (p - o), row by row
                    x = np.linspace(0, beam.L, len(pts))
                    d = shown[arm.n_q + arm.off[i] : arm.n_q + arm.off[i] + beam.n]
                    u = np.zeros_like(x)  # the foreshortening, quadratic in k
                    for ms, lo in ((beam.modes_y, 0), (beam.modes_z, beam.n_y)):
                        if ms is not None and beam.stiffening:
                            dc = d[lo : lo + ms.n]
                            u -= 0.5 * np.einsum("a,abx,b->x", dc, S_at(ms, x), dc)
                    np.testing.assert_allclose(loc[:, 0], x + u, rtol=0, atol=1e-13)
                    local[k, i] = loc[:, 1:]
                    if i == first:
                        axial = u[:, None] * R[:, 0][None, :]
                # the first beam's world deflection from the undeformed line, its
                # foreshortening (quadratic in k) aside
                d = c.beams[first] - c0.bodies[first][:-1] - axial
                local[k, "world"] = d
            for key in [i for i, b in enumerate(arm.beams) if b is not None] + ["world"]:
                ref = local[1.0, key]
                scale = np.max(np.abs(ref))
                assert scale > 0, (name, key)
                for k in (4.0, 50.0):
                    err = np.max(np.abs(local[k, key] - k * ref)) / (k * scale)
                    assert err < 1e-12, (name, key, k, err)


def test_a_cantilevers_centreline_is_its_clamped_free_mode():
    """One horizontal beam bending in x-y with its first mode only: v(x) = a phi_1(x) with the
    closed-form clamped-free shape (mean square 1, phi_1(L) = 2); w(x) = b phi_2(x) for the
    second mode in x-z (its sign such that phi_2(L) > 0, as flexarm normalises them)."""
    L = 0.8
    beam = Beam.clamped_free(L, 0.5, EIy=2.0, EIz=2.0, n_bend=2, stiffening=False)
    arm = SpatialArm(axes=[[0, 0, 1.0]], R0=[np.eye(3)], p0=[[0, 0, 0]],
                     bodies=(RigidBody(),), beams=(beam,))  # fmt: skip
    roots = (1.8751040687119611, 4.6940911329741745)

    def phi(z: float, x: np.ndarray) -> np.ndarray:
        s = (math.cosh(z) + math.cos(z)) / (math.sinh(z) + math.sin(z))
        b = z * x / L
        shape = np.cosh(b) - np.cos(b) - s * (np.sinh(b) - np.sin(b))
        end = math.cosh(z) - math.cos(z) - s * (math.sinh(z) - math.sin(z))
        return shape * math.copysign(1.0, end)  # flexarm's modes point up at the tip

    a1, a2 = 0.03, -0.004
    c = sp.centrelines(arm, [0.0, a1, 0.0, 0.0, a2], n_points=21)
    pts = c.beams[0]
    x = np.linspace(0, L, 21)
    np.testing.assert_allclose(pts[:, 0], x, rtol=0, atol=1e-15)
    np.testing.assert_allclose(pts[:, 1], a1 * phi(roots[0], x), rtol=0, atol=1e-9)
    np.testing.assert_allclose(pts[:, 2], a2 * phi(roots[1], x), rtol=0, atol=1e-9)
    assert abs(phi(roots[0], np.array([L]))[0] - 2.0) < 1e-9


def test_a_twist_leaves_the_beam_straight_and_turns_the_later_axes(arms):
    """A torsion coordinate alone does not move the beam's samples off its axis; it turns the
    frame after the beam, and with it the joint offset from the beam's tip."""
    arm = arms["soft"]
    psi = np.zeros(arm.n)
    psi[arm.n_q + arm.off[1] + 4] = 0.3  # the torsion mode of the middle body
    c = sp.centrelines(arm, psi)
    r = sp.centrelines(arm, np.zeros(arm.n))
    np.testing.assert_allclose(c.beams[1], r.beams[1], rtol=0, atol=1e-15)
    # joint 3 sits off the beam's axis: the twist swings it about the axis, at its distance
    assert np.linalg.norm(c.joints[2] - r.joints[2]) > 0.01
    for s in (c, r):
        assert (
            abs(np.linalg.norm(s.joints[2] - s.beams[1][-1]) - math.hypot(0.04, 0.02, 0.03)) < 1e-15
        )
    # its axis (x, the beam's axis) is the twist's: unchanged; a y axis there would turn
    np.testing.assert_allclose(c.axes, r.axes, rtol=0, atol=1e-15)
    kin = sd.forward_kinematics(arm, psi)
    R_twist = kin.distal[1, :3, :3]
    assert abs(R_twist[:, 1] @ [0.0, math.cos(0.3), math.sin(0.3)] - 1.0) < 1e-12


def test_the_reach_and_the_automatic_exaggeration(arms):
    """The reach is the undeformed centreline's length from the first joint (joint offsets,
    beam lengths, tip offset); the automatic factor puts the largest displacement at ~10 %
    of it (the planar figures' rounding), and is 1 for a rigid arm."""
    arm = arms["soft"]
    # joint 1 -> joint 2, the beam, its tip -> joint 3, joint 3 -> the tip point
    expected = math.hypot(0.05, 0.2) + 0.5 + math.dist((0, 0, 0), (0.04, 0.02, 0.03))
    expected += math.hypot(0.12, 0.03)
    assert abs(sp.reach(arm) - expected) < 1e-14
    _t, hist = _history(arm)
    k = sp.auto_exaggeration_3d(arm, hist)
    worst = 0.0
    for psi in hist:
        a, b = sp.centrelines(arm, psi), sp.centrelines(arm, psi, exaggeration=0.0)
        worst = max(worst, max(float(np.linalg.norm(p - q, axis=1).max())
                               for p, q in zip(a.bodies, b.bodies, strict=True)))  # fmt: skip
    raw = 0.1 * sp.reach(arm) / worst
    assert k >= 1 and abs(k - raw) <= 0.05 * raw + 0.5, (k, raw)
    assert sp.auto_exaggeration_3d(arm.rigid(), _history(arm.rigid())[1]) == 1.0
    assert sp.auto_exaggeration_3d(arm, np.zeros(arm.n)) == 1.0


# --------------------------------------------------------------------------- the figures
def _lines_3d(ax):
    from mpl_toolkits.mplot3d.art3d import Line3D

    return [ln for ln in ax.get_lines() if isinstance(ln, Line3D)]


def test_plot_arm_3d_draws_a_labelled_equal_scale_3d_figure(arms):
    """One 3-D axes labelled x, y, z [m]; the deflection factor in the title; the deformed
    arm's line is the centreline polyline; one scale on the three axes (box from the
    limits); joint-axis arrows; into a given 3-D axes as well."""
    arm = arms["soft"]
    psi = _psi(arm, np.random.default_rng(1))
    fig = sp.plot_arm_3d(arm, psi, exaggeration=25)
    (ax,) = fig.axes
    assert ax.name == "3d"
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x [m]", "y [m]", "z [m]")
    assert "deflection x 25" in ax.get_title()
    labels = [ln.get_label() for ln in _lines_3d(ax)]
    assert "undeformed" in labels and "deformed (x 25)" in labels
    line = _lines_3d(ax)[labels.index("deformed (x 25)")]
    xs, ys, zs = line.get_data_3d()
    np.testing.assert_allclose(np.c_[xs, ys, zs], sp.centrelines(arm, psi, 25).polyline())
    spans = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    box = np.asarray(ax.get_box_aspect())
    np.testing.assert_allclose(box / box.max(), spans / spans.max(), rtol=1e-9)
    assert ax.collections, "joint axes drawn as arrows"
    assert [t.get_text() for t in ax.get_legend().get_texts()][-1] == "joint axes"

    # a rigid arm: "rigid", no undeformed ghost; several configurations: a tip path
    rigid = arm.rigid()
    _t, hist = _history(rigid, n_t=4)
    fig2 = sp.plot_arm_3d(rigid, hist, joint_axes=False)
    ax2 = fig2.axes[0]
    assert ax2.get_title().endswith("rigid")
    labels2 = [ln.get_label() for ln in _lines_3d(ax2)]
    assert "undeformed" not in labels2 and not ax2.collections
    assert [lb for lb in labels2 if lb.startswith("configuration")] == [
        f"configuration {m}" for m in (1, 2, 3, 4)
    ]
    path = _lines_3d(ax2)[labels2.index("tip path")]
    tips = [sd.forward_kinematics(rigid, p).tip for p in hist]
    np.testing.assert_allclose(np.c_[path.get_data_3d()], np.array(tips), atol=1e-14)

    # into a caller's axes
    from matplotlib.figure import Figure

    own = Figure()
    ax3 = own.add_subplot(projection="3d")
    assert sp.plot_arm_3d(arm, psi, ax=ax3, title="mine") is own
    assert ax3.get_title().startswith("mine\n")
    sub = own.subfigures(1, 2)[1]
    assert sp.plot_arm_3d(arm, psi, ax=sub.add_subplot(projection="3d")) is own
    with pytest.raises(InvalidConfig) as e:
        sp.plot_arm_3d(arm, psi, ax=own.add_subplot(2, 2, 1))
    assert e.value.field == "ax"


def test_a_flat_arm_keeps_a_box(arms):
    """A planar arm (from_planar, z = 0 everywhere) still gets a z extent (a share of the
    largest), at the same scale as x and y."""
    arm = arms["four_link"]
    fig = sp.plot_arm_3d(arm, _psi(arm, np.random.default_rng(2)))
    ax = fig.axes[0]
    spans = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    assert spans[2] >= sp.MIN_EXTENT * spans.max() * 0.999
    box = np.asarray(ax.get_box_aspect())
    np.testing.assert_allclose(box / box.max(), spans / spans.max(), rtol=1e-9)


def test_plot_snapshots_3d_fades_the_snapshots_along_the_tip_path(arms):
    """n snapshots coloured and fading in time (alpha rising), the tip path of every step,
    a time colour bar."""
    arm = arms["soft"]
    t, hist = _history(arm, n_t=40, t_end=2.0)
    fig = sp.plot_snapshots_3d(arm, t, hist, n_snapshots=5, exaggeration=10)
    ax = fig.axes[0]
    assert ax.name == "3d" and "deflection x 10" in ax.get_title()
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x [m]", "y [m]", "z [m]")
    arm_lines = [ln for ln in _lines_3d(ax) if ln.get_linewidth() == 1.8]
    assert len(arm_lines) == 5
    alphas = [ln.get_alpha() for ln in arm_lines]
    assert alphas == sorted(alphas) and alphas[0] < alphas[-1] == 1.0
    assert len({ln.get_color() if isinstance(ln.get_color(), str) else tuple(ln.get_color())
                for ln in arm_lines}) == 5  # fmt: skip
    labels = [ln.get_label() for ln in _lines_3d(ax)]
    path = _lines_3d(ax)[labels.index("tip path (deflection x 10)")]
    assert len(path.get_data_3d()[0]) == 40
    assert any(a.get_ylabel() == "t [s]" for a in fig.axes[1:])


@pytest.mark.slow
# --------------------------------------------------------------------------- the GIF
def test_animate_3d_writes_a_gif_of_the_expected_frames(arms, tmp_path):
    """max_frames frames (or every step when fewer), the frame duration from fps, a looping
    GIF; the frames differ (the arm moves)."""
    from PIL import Image

    arm = arms["soft"]
    t, hist = _history(arm, n_t=30)
    out = sp.animate_3d(arm, t, hist, tmp_path / "sub" / "arm.gif", fps=10, max_frames=6, dpi=40)
    assert out == tmp_path / "sub" / "arm.gif"
    with Image.open(out) as im:
        assert im.n_frames == 6
        assert im.info["duration"] == 100
        first = np.asarray(im.convert("RGB"))
        im.seek(3)
        later = np.asarray(im.convert("RGB"))
    assert np.any(first != later)
    short = sp.animate_3d(arm, t[:4], hist[:4], tmp_path / "short.gif", max_frames=50, dpi=40)
    with Image.open(short) as im:
        assert im.n_frames == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.gif", "sub"]


def test_a_failed_gif_write_leaves_no_file(arms, tmp_path, monkeypatch):
    """The GIF is written to a temporary file renamed on success: a writer failing half-way
    leaves neither the destination nor a temporary file (and an old file untouched)."""
    arm = arms["soft"]
    t, hist = _history(arm, n_t=5)

    def broken(frames, path, fps):
        Path(path).write_bytes(b"GIF89a half")
        raise OSError("disk full")

    monkeypatch.setattr(sp, "_write_gif", broken)
    dest = tmp_path / "arm.gif"
    with pytest.raises(OSError, match="disk full"):
        sp.animate_3d(arm, t, hist, dest, max_frames=3, dpi=30)
    assert list(tmp_path.iterdir()) == []
    dest.write_bytes(b"old")
    with pytest.raises(OSError, match="disk full"):
        sp.animate_3d(arm, t, hist, dest, max_frames=3, dpi=30)
    assert dest.read_bytes() == b"old" and list(tmp_path.iterdir()) == [dest]


# --------------------------------------------------------------------------- bad input
def test_bad_input_is_refused_naming_the_field(arms, tmp_path):
    """Wrong-sized or non-finite psi, negative or NaN exaggeration, mismatched or decreasing
    time, bad counts: InvalidConfig naming the field and the value, before any drawing."""
    arm = arms["soft"]
    psi = np.zeros(arm.n)
    t, hist = _history(arm, n_t=5)

    def refused(call, field, value=None):
        with pytest.raises(InvalidConfig) as e:
            call()
        assert e.value.field == field, (e.value.field, str(e.value))
        assert field.split("[")[0] in str(e.value)
        if value is not None:
            assert e.value.value == value or (
                isinstance(value, float) and math.isnan(value) and math.isnan(e.value.value)
            )
        return e.value

    err = refused(lambda: sp.centrelines(arm, np.zeros(arm.n + 1)), "psi")
    assert f"({arm.n},)" in str(err) and f"({arm.n + 1},)" in str(err)
    refused(lambda: sp.centrelines(arm, np.zeros((2, arm.n))), "psi")
    nan = psi.copy()
    nan[4] = np.nan
    refused(lambda: sp.centrelines(arm, nan), "psi[4]", float("nan"))
    refused(lambda: sp.plot_arm_3d(arm, nan), "psi[4]", float("nan"))
    refused(lambda: sp.centrelines(arm, psi, exaggeration=-2.0), "exaggeration", -2.0)
    refused(lambda: sp.plot_arm_3d(arm, psi, exaggeration=-1), "exaggeration", -1)
    refused(lambda: sp.plot_arm_3d(arm, psi, exaggeration=float("nan")), "exaggeration")
    refused(lambda: sp.plot_arm_3d(arm, psi, exaggeration=True), "exaggeration", True)
    refused(lambda: sp.centrelines(arm, psi, n_points=1), "n_points", 1)
    refused(lambda: sp.plot_arm_3d(arm, [psi, np.zeros(arm.n - 1)]), "psi")
    refused(lambda: sp.plot_arm_3d(arm, np.zeros((0, arm.n))), "psi")
    refused(lambda: sp.centrelines("arm", psi), "arm")
    bad = hist.copy()
    bad[2, 1] = np.inf
    refused(lambda: sp.plot_snapshots_3d(arm, t, bad), "psi_history[2, 1]", math.inf)
    refused(lambda: sp.plot_snapshots_3d(arm, t, psi), "psi_history")
    refused(lambda: sp.plot_snapshots_3d(arm, t[:-1], hist), "time")
    refused(lambda: sp.plot_snapshots_3d(arm, t[::-1], hist), "time[1]")
    refused(lambda: sp.plot_snapshots_3d(arm, t, hist, n_snapshots=0), "n_snapshots", 0)
    gif = tmp_path / "x.gif"
    refused(lambda: sp.animate_3d(arm, t, hist, gif, fps=0), "fps", 0)
    refused(lambda: sp.animate_3d(arm, t, hist, gif, max_frames=0), "max_frames", 0)
    refused(lambda: sp.animate_3d(arm, t, hist, gif, exaggeration=-3.0), "exaggeration", -3.0)
    nan_t = t.copy()
    nan_t[3] = np.nan
    refused(lambda: sp.animate_3d(arm, nan_t, hist, gif), "time[3]", float("nan"))
    assert not gif.exists()

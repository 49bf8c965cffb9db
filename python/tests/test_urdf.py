"""URDF import from Python against Pinocchio's own parser, its errors (ModelError), and the 3-D
view of a run rendered in a real headless browser (Chromium)."""

from __future__ import annotations

import importlib.metadata
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

import bracing

ROOT = pathlib.Path(__file__).resolve().parents[2]
ROBOTS = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
}
STATES = 50
TOL = 1e-10


def robot_path(name: str) -> pathlib.Path:
    """The URDF in the installed example-robot-data (nothing vendored)."""
    dist = importlib.metadata.distribution("example-robot-data")
    base = pathlib.Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    return base / ROBOTS[name]


@pytest.fixture(scope="module")
def overlay(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    path = tmp_path_factory.mktemp("overlay") / "independent.toml"
    path.write_text('mimic = "independent"\n')  # as Pinocchio's buildModelFromUrdf
    return path


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_urdf_robot_matches_pinocchio(name: str, overlay: pathlib.Path) -> None:
    urdf = robot_path(name)
    ours = bracing.Model.from_urdf(urdf, overlay)
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    joints = range(1, model.njoints)
    bodies = [
        next(f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == j)
        for j in joints
    ]
    assert ours.link_names == bodies, "joint order differs from Pinocchio's"
    rng = np.random.default_rng(7)
    worst = {"M": 0.0, "rnea": 0.0, "g": 0.0, "origins": 0.0}
    for _ in range(STATES):
        theta = rng.uniform(-np.pi, np.pi, ours.dof)
        qd = rng.uniform(-2, 2, ours.dof)
        qdd = rng.uniform(-5, 5, ours.dof)
        q = np.zeros(model.nq)
        for j in joints:
            jm = model.joints[j]
            if jm.nq == 2:  # continuous joint: (cos q, sin q)
                q[jm.idx_q : jm.idx_q + 2] = np.cos(theta[jm.idx_v]), np.sin(theta[jm.idx_v])
            else:
                q[jm.idx_q] = theta[jm.idx_v]
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        worst["M"] = max(worst["M"], np.abs(ours.mass_matrix(theta) - m).max())
        tau = pin.rnea(model, data, q, qd, qdd)
        worst["rnea"] = max(worst["rnea"], np.abs(ours.rnea(theta, qd, qdd) - tau).max())
        g = pin.computeGeneralizedGravity(model, data, q)
        worst["g"] = max(worst["g"], np.abs(ours.gravity_torques(theta) - g).max())
        pin.forwardKinematics(model, data, q)
        origins = np.array([data.oMi[j].translation for j in joints])
        worst["origins"] = max(worst["origins"], np.abs(ours.link_origins(theta) - origins).max())
    print(name, {k: f"{v:.2e}" for k, v in worst.items()})
    assert max(worst.values()) <= TOL, worst


def robot(body: str) -> str:
    return f'<?xml version="1.0"?>\n<robot name="r">\n<link name="world"/>\n{body}\n</robot>\n'


GOOD_LINK = (
    '<link name="a"><inertial><mass value="1"/>'
    '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'
)


def joint(kind: str, extra: str = "") -> str:
    return (
        f'<joint name="j1" type="{kind}"><parent link="world"/><child link="a"/>'
        f'<axis xyz="0 0 1"/>{extra}</joint>'
    )


@pytest.mark.parametrize(
    ("text", "words"),
    [
        (robot(GOOD_LINK + "\n" + joint("revolute"))[:-30], ["URDF", "line"]),
        (robot(GOOD_LINK + "\n" + joint("floating")), ["floating", "line 5", 'joint name="j1"']),
        (
            robot(GOOD_LINK.replace('value="1"', 'value="-1"') + joint("revolute")),
            ["negative mass", "line 4"],
        ),
        (robot(GOOD_LINK.replace('ixy="0" ', "") + joint("revolute")), ["ixy", "<inertia>"]),
        (
            robot(
                GOOD_LINK + '\n<joint name="j1" type="revolute"><parent link="ghost"/>'
                '<child link="a"/></joint>'
            ),
            ['"ghost" is not defined', "line 5"],
        ),
    ],
    ids=["truncated", "floating", "negative mass", "missing ixy", "missing parent"],
)
def test_bad_urdf_raises_model_error(tmp_path: pathlib.Path, text: str, words: list[str]) -> None:
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(bracing.ModelError) as info:
        bracing.Model.from_urdf(path)
    for w in words:
        assert w in str(info.value), str(info.value)


def test_a_massless_body_carrying_mass_warns(tmp_path: pathlib.Path) -> None:
    """A massless link between two joints: loaded, with a UserWarning and Model.warnings; its
    mass matrix at q = 0 is the child's inertia about each axis (parallel axes: 1 + 1·0.5²)."""
    mid = (
        '<link name="mid"/>\n<joint name="j0" type="revolute"><parent link="world"/>'
        '<child link="mid"/><axis xyz="0 0 1"/></joint>\n'
    )
    child = GOOD_LINK + (
        '\n<joint name="j1" type="revolute"><parent link="mid"/><child link="a"/>'
        '<origin xyz="0.5 0 0"/><axis xyz="0 0 1"/></joint>'
    )
    path = tmp_path / "massless.urdf"
    path.write_text(robot(mid + child))
    with pytest.warns(UserWarning, match='"mid".*no mass'):
        model = bracing.Model.from_urdf(path)
    assert len(model.warnings) == 1 and '"mid"' in model.warnings[0]
    np.testing.assert_allclose(model.mass_matrix([0.0, 0.0]), [[1.25, 1.0], [1.0, 1.0]], atol=1e-12)
    plain = tmp_path / "plain.urdf"
    plain.write_text(robot(GOOD_LINK + "\n" + joint("revolute")))
    assert bracing.Model.from_urdf(plain).warnings == []
    # On one axis through the child's centre the mass matrix is singular: refused.
    path.write_text(robot(mid + child.replace('xyz="0.5 0 0"', 'xyz="0 0 0"')))
    with pytest.raises(bracing.ModelError, match="singular"):
        bracing.Model.from_urdf(path)


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_animate_writes_a_gif_when_asked(tmp_path: pathlib.Path) -> None:
    scenario = bracing.Scenario.from_file(ROOT / "scenarios" / "paper.toml")
    scenario.simulation.duration = 0.5
    result = scenario.run()
    gif = tmp_path / "run.gif"
    result.animate(gif, scenario=scenario, max_frames=3)
    assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    with pytest.raises(ValueError, match="unsupported extension"):
        result.animate(tmp_path / "run.txt")


def test_a_result_carries_what_animate_needs(tmp_path: pathlib.Path) -> None:
    """Without the scenario: the result records its model and contacts (also through its
    JSON file), and animate draws the links from that model, as with the scenario."""
    from bracing import _animate

    scenario = bracing.Scenario.from_file(ROOT / "scenarios" / "paper.toml")
    scenario.simulation.duration = 0.2
    result = scenario.run()
    saved = tmp_path / "run.json"
    result.to_json(saved)
    for r in (result, bracing.Result.from_json(saved)):
        model, contacts = _animate.geometry(r)
        assert model == scenario.load_model()
        given = [(c.name or c.point, c.point) for c in scenario.contacts]
        assert [(name, point) for name, point, _ in contacts] == given
        surface, table = contacts[0][2], scenario.contacts[0].surface
        assert isinstance(table, bracing.Plane)
        assert list(surface.normal) == list(table.normal) and surface.offset == table.offset
        # The recorded model's kinematics at the recorded q: the hand is the tip of the last
        # 0.5 m rod of the paper arm.
        origins = np.asarray(model.link_origins(np.asarray(r.q)[-1]))
        reach = np.linalg.norm(np.asarray(r.points["hand"])[-1] - origins[-1])
        assert abs(reach - 0.5) < 1e-9, reach
        gif = tmp_path / "alone.gif"
        r.animate(gif, max_frames=2)
        assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_animate_writes_html_that_a_browser_shows(tmp_path: pathlib.Path) -> None:
    """The animate example's HTML of the paper run, opened in headless Chromium: the
    screenshot must show the arm (link-blue pixels), not a blank or broken page."""
    browser = chromium()
    if browser is None:
        pytest.skip("chromium is not installed (./test.sh installs it)")
    from PIL import Image

    html = tmp_path / "paper.html"
    example = ROOT / "python" / "examples" / "animate.py"
    subprocess.run(
        [sys.executable, str(example), "--out", str(html), "--duration", "1", "--frames", "10"],
        check=True,
        capture_output=True,
        timeout=120,
    )
    text = html.read_text()
    assert "<script" in text and "data:image/png;base64" in text
    assert "<link" not in text, "the page must need no network"
    shot = tmp_path / "shot.png"
    subprocess.run(
        [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--window-size=800,800",
            f"--screenshot={shot}",
            html.as_uri(),
        ],
        check=True,
        capture_output=True,
        timeout=60,
    )
    pixels = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    # matplotlib's tab:blue (31, 119, 180) is only drawn by the links.
    blue = np.linalg.norm(pixels - np.array([31.0, 119.0, 180.0]), axis=2) < 40
    assert pixels.std() > 10, "blank page"
    assert blue.sum() > 200, f"no arm in the screenshot ({blue.sum()} link pixels)"
    keep = ROOT / "target" / "animate"
    keep.mkdir(parents=True, exist_ok=True)
    shutil.copy(shot, keep / "paper_chromium.png")
    print(f"screenshot: {blue.sum()} link pixels, std {pixels.std():.1f}", file=sys.stderr)


def share_dir() -> pathlib.Path:
    """The folder holding the example-robot-data package (``share/``)."""
    dist = importlib.metadata.distribution("example-robot-data")
    return pathlib.Path(str(dist.locate_file("cmeel.prefix/share")))


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_mesh_spheres_hold_the_vertices_pinocchio_reads(name: str, overlay: pathlib.Path) -> None:
    """Every collision mesh of the robot, read by Pinocchio's own loader (coal, Assimp) and
    placed on its joint: all its vertices lie inside one of our spheres on the same link, and
    each link has as many shapes as Pinocchio has geometry objects on it."""
    urdf = robot_path(name)
    ours = bracing.Model.from_urdf(urdf, overlay)
    model = pin.buildModelFromUrdf(str(urdf))
    geoms = pin.buildGeomFromUrdf(model, str(urdf), pin.COLLISION, package_dirs=[str(share_dir())])
    links = ["base", *ours.link_names]
    on_link: dict[str, list[tuple[np.ndarray, float]]] = {link: [] for link in links}
    for c in ours.collisions:
        shape = c["shape"]
        if "center" in shape:
            on_link[c["link"]].append((np.asarray(shape["center"]), shape["radius"]))
        else:
            on_link[c["link"]].append((np.full(3, np.nan), 0.0))
    meshes, vertices, radii = 0, 0, []
    for obj in geoms.geometryObjects:
        link = links[obj.parentJoint]
        count = sum(o.parentJoint == obj.parentJoint for o in geoms.geometryObjects)
        assert len(on_link[link]) == count, f"{link}: {len(on_link[link])} shapes ≠ {count}"
        if not obj.meshPath or not hasattr(obj.geometry, "vertices"):
            continue
        v = np.asarray(obj.geometry.vertices())  # scaled by the loader
        placed = v @ obj.placement.rotation.T + obj.placement.translation
        # Assimp keeps vertices in float32: 1e-7 m covers its rounding of the file's numbers.
        inside = [
            r for c, r in on_link[link] if np.linalg.norm(placed - c, axis=1).max() <= r + 1e-7
        ]
        assert inside, f"{name}: no sphere on {link} holds the vertices of {obj.meshPath}"
        meshes, vertices = meshes + 1, vertices + len(v)
        radii.append(min(inside))
    assert meshes > 0
    print(
        f"{name}: {meshes} meshes, {vertices} vertices inside their spheres, radii "
        f"{min(radii):.3f}..{max(radii):.3f} m, {len(ours.candidate_names)} candidates",
        file=sys.stderr,
    )


def test_mesh_options_and_errors(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """meshes="skip" reads none; a URDF moved out of its package finds its meshes through
    package_dirs or ROS_PACKAGE_PATH, and otherwise names the link, the file and the line."""
    urdf = robot_path("ur5")
    share = share_dir()
    assert (share / "example-robot-data").is_dir()
    spheres = bracing.Model.from_urdf(urdf)
    skipped = bracing.Model.from_urdf(urdf, meshes="skip")
    assert len(spheres.collisions) == 8 and len(skipped.collisions) == 1  # a box stays
    moved = tmp_path / "ur5.urdf"
    moved.write_text(urdf.read_text())
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    with pytest.raises(bracing.ModelError) as info:
        bracing.Model.from_urdf(moved)
    message = str(info.value)
    line = next(k for k, t in enumerate(moved.read_text().splitlines(), 1) if "collision/" in t)
    for w in ["not found", "base.stl", f"line {line}", "<link name=", "skip"]:
        assert w in message, message
    assert bracing.Model.from_urdf(moved, package_dirs=[share]) == spheres
    monkeypatch.setenv("ROS_PACKAGE_PATH", f"/nonexistent:{share}")
    assert bracing.Model.from_urdf(moved) == spheres
    with pytest.raises(bracing.InputError, match="spheres"):
        bracing.Model.from_urdf(urdf, meshes="boxes")  # type: ignore[arg-type]
    over = tmp_path / "sub" / "ur5.overlay.toml"
    over.parent.mkdir()
    over.write_text('package_dirs = ["../share"]\n')
    (tmp_path / "share").symlink_to(share)
    monkeypatch.delenv("ROS_PACKAGE_PATH")
    assert bracing.Model.from_urdf(moved, over) == spheres
    over.write_text('meshes = "skip"\n')
    assert bracing.Model.from_urdf(moved, over) == skipped


def test_robot_data_dir_is_the_installed_package_and_needs_no_variable() -> None:
    """With ``BRACING_ROBOT_DATA`` unset, a fresh interpreter finds the package's robots folder
    (as importlib.metadata gives it) and loads the Panda scenario through the overlay's
    ``${BRACING_ROBOT_DATA}``; a set variable wins; an unusable one is a ModelError naming it."""
    expected = robot_path("panda").parents[2]
    env = {k: v for k, v in os.environ.items() if k not in ("BRACING_ROBOT_DATA", "BRACING_PYTHON")}
    root = pathlib.Path(__file__).resolve().parents[2]
    script = (
        "import bracing\n"
        "print(bracing.robot_data_dir())\n"
        f"sc = bracing.Scenario.from_file({str(root / 'scenarios' / 'panda_brace.toml')!r})\n"
        "print(sc.load_model().dof)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    assert pathlib.Path(out[0]) == expected
    assert out[1] == "7"
    env["BRACING_ROBOT_DATA"] = "/nonexistent/robots"
    script = (
        "import bracing\n"
        "print(bracing.robot_data_dir())\n"
        "try:\n"
        f"    bracing.Scenario.from_file({str(root / 'scenarios' / 'panda_brace.toml')!r})"
        ".load_model()\n"
        "except bracing.ModelError as e:\n"
        "    print('ModelError', '/nonexistent/robots' in str(e))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["/nonexistent/robots", "ModelError", "True"]

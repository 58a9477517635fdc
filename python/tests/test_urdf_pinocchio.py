"""`robopt import urdf` on real robots' URDFs (example-robot-data), held
against Pinocchio reading the same files: the imported arm's tool point
along a simulated motion (forward kinematics), its feed-forward torques
(inverse dynamics, `rnea` + B q̇) and each step's acceleration (forward
dynamics, `aba` at τ − B q̇).

Pinocchio (`pin`) and `example-robot-data` come from PyPI into the test
environment (scripts/python-env); without them these tests skip, saying so."""

import math
import pathlib
import re
import site
import subprocess
import tomllib

import numpy as np
import pytest

from conftest import robopt_binary

pin = pytest.importorskip("pinocchio", reason="Pinocchio (PyPI `pin`) is not installed: scripts/python-env installs it")


def robots_folder() -> pathlib.Path:
    for root in site.getsitepackages():
        folder = pathlib.Path(root) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if folder.is_dir():
            return folder
    pytest.skip("example-robot-data is not installed: scripts/python-env installs it")


# (URDF under example-robot-data/robots, tip link, joints on the chain).
ROBOTS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", 6),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "tool0", 6),
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp", 7),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", 6),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_eef", 7),
    "z1": ("z1_description/urdf/z1.urdf", "gripperStator", 6),
    "so101": ("so_arm_description/urdf/so101.urdf", "gripper_frame_link", 5),
    "baxter": ("baxter_description/urdf/baxter.urdf", "right_gripper", 7),
}


def robopt(*args: str) -> str:
    done = subprocess.run([str(robopt_binary()), *map(str, args)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"robopt {' '.join(map(str, args))}: {done.stderr}"
    return done.stdout


def chain_model(urdf: pathlib.Path, tip: str):
    """Pinocchio's model of the URDF with every joint off the root-to-tip
    chain locked at 0 (as the importer locks them), and the tip's frame."""
    full = pin.buildModelFromUrdf(str(urdf))
    joint = full.frames[full.getFrameId(tip, pin.FrameType.BODY)].parentJoint
    chain = []
    while joint != 0:
        chain.append(joint)
        joint = full.parents[joint]
    locked = [j for j in range(1, full.njoints) if j not in chain]
    model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
    return model, model.getFrameId(tip, pin.FrameType.BODY)


def configuration(model, q):
    """Pinocchio's configuration vector of joint angles (a continuous
    joint is cos, sin)."""
    values = []
    for joint, angle in zip(list(model.joints)[1:], q):
        values += [math.cos(angle), math.sin(angle)] if joint.nq == 2 else [angle]
    return np.array(values)


def quintic(t, duration, q0, qf):
    """docs/model.md §2's time law: position, velocity, acceleration."""
    s = t / duration
    shape = (10 * s**3 - 15 * s**4 + 6 * s**5, (30 * s**2 - 60 * s**3 + 30 * s**4) / duration,
             (60 * s - 180 * s**2 + 120 * s**3) / duration**2)
    return q0 + (qf - q0) * shape[0], (qf - q0) * shape[1], (qf - q0) * shape[2]


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_an_imported_robot_moves_as_pinocchio_says(name, tmp_path):
    relative, tip, joints = ROBOTS[name]
    urdf = robots_folder() / relative
    out = tmp_path / f"{name}.toml"
    said = robopt("import", "urdf", urdf, "--tip", tip, "--out", out)
    assert f"{joints} joints" in said, said
    text = out.read_text()
    problem = tomllib.loads(text)
    links = problem["arm"]["link"]
    assert len(links) == joints
    # No disturbance, so every torque is the feed-forward one; link 1's
    # mass a design variable at its own value, for `simulate --design`.
    text = re.sub(r"torque_sigma = \[[^\]]*\]", "torque_sigma = [" + ", ".join(["0.0"] * joints) + "]", text)
    mass = links[0]["m"]
    text = text.replace(f"\nm = {mass!r}\n", f"\nm = {{ bounds = [{mass / 2!r}, {mass * 2!r}], tolerance = 0.01 }}\n", 1)
    (tmp_path / "p.toml").write_text(text)
    csv = tmp_path / "motion.csv"
    robopt("simulate", "--problem", tmp_path / "p.toml", "--design", repr(mass), "--json", "--trajectory-csv", csv)
    rows = np.array([[float(v) if v else np.nan for v in line.split(",")] for line in csv.read_text().splitlines()[1:]])
    n = joints
    q, qd, tau, x = rows[:, 1:1 + n], rows[:, 1 + n:1 + 2 * n], rows[:, 1 + 2 * n:1 + 3 * n], rows[:, 1 + 3 * n:4 + 3 * n]
    assert np.isfinite(q).all() and np.isfinite(x).all(), "the imported arm's simulation stays finite"

    model, frame = chain_model(urdf, tip)
    data = model.createData()
    assert model.nv == n
    damping = np.array([link.get("friction", 0.0) for link in links])
    np.testing.assert_allclose(np.array(model.damping), damping, rtol=0, atol=1e-12)

    # Forward kinematics: the tool point of every step, in the root's frame.
    worst_x = 0.0
    for k in range(len(rows)):
        pin.framesForwardKinematics(model, data, configuration(model, q[k]))
        worst_x = max(worst_x, np.abs(data.oMf[frame].translation - x[k]).max())
    assert worst_x < 1e-9, f"{name}: the tool point is {worst_x:.2e} m off Pinocchio's"

    # Inverse dynamics: the feed-forward torque at the desired state.
    task, dt = problem["task"], problem["simulation"]["dt"]
    q0, qf = np.array(task["start_q"]), np.array(task["destination_q"])
    steps = round(task["duration"] / dt)
    worst_tau, torque = 0.0, 1.0
    for k in range(steps):
        qq, vv, aa = quintic(k * dt, task["duration"], q0, qf)
        expected = pin.rnea(model, data, configuration(model, qq), vv, aa) + damping * vv
        worst_tau = max(worst_tau, np.abs(expected - tau[k]).max())
        torque = max(torque, np.abs(expected).max())
    assert worst_tau < 1e-9 * torque, f"{name}: torques {worst_tau:.2e} N·m off Pinocchio's (of {torque:.2e})"

    # Forward dynamics: with one Euler step a period, each step's change of
    # q̇ is dt·aba(q, q̇, τ − B q̇). Where the URDF's damping made the
    # importer write substeps, the same motion with dt/substeps and one.
    substeps = problem["simulation"].get("substeps", 1)
    if substeps > 1:
        assert name in ("xarm7", "z1"), f"{name} needed {substeps} substeps"
        dt /= substeps
        text = text.replace(f"\nsubsteps = {substeps}\n", "\nsubsteps = 1\n").replace("\ndt = 0.001\n", f"\ndt = {dt!r}\n")
        (tmp_path / "p.toml").write_text(text)
        robopt("simulate", "--problem", tmp_path / "p.toml", "--design", repr(mass), "--trajectory-csv", csv)
        rows = np.array([[float(v) if v else np.nan for v in line.split(",")] for line in csv.read_text().splitlines()[1:]])
        q, qd, tau = rows[:, 1:1 + n], rows[:, 1 + n:1 + 2 * n], rows[:, 1 + 2 * n:1 + 3 * n]
    worst_a, acceleration = 0.0, 1.0
    for k in range(len(rows) - 1):
        expected = pin.aba(model, data, configuration(model, q[k]), qd[k], tau[k] - damping * qd[k])
        worst_a = max(worst_a, np.abs(expected - (qd[k + 1] - qd[k]) / dt).max())
        acceleration = max(acceleration, np.abs(expected).max())
    assert worst_a < 1e-7 * acceleration, f"{name}: q̈ {worst_a:.2e} rad/s² off Pinocchio's (of {acceleration:.2e})"
    print(f"{name}: tool {worst_x:.1e} m, τ {worst_tau:.1e} of {torque:.1e} N·m, q̈ {worst_a:.1e} of {acceleration:.1e} rad/s²")

"""Controllers as data: a ControllerSpec validates with the field named, and builds the
same controller as the hand assembly it replaced.

Each example session's shipped spec equals the live loop's spec for that session, and
built it makes the same QP data (every matrix and vector, bit for bit) and the same
solutions (to 1e-9, no fallback) as the hand assembly on 20 random states; so does the
standing controller of the humanoid demonstrator."""

from __future__ import annotations

import itertools
import json
import zipfile
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from server.examples import example_spec
from server.live import initial_controller, session_root
from wbc import specs
from wbc.actuation import ActuationModel
from wbc.bindings import (
    AccelerationFieldBinding,
    AccelerationLimitBinding,
    CartesianBinding,
    JointBinding,
    PoseReference,
    PotentialFieldBinding,
)
from wbc.com import CoMBinding, CoMTask
from wbc.composition import build
from wbc.controllers import (
    CartesianAccelerationController,
    CartesianPositionController,
    CoMPositionController,
    JointAccelerationController,
    JointLimitAvoidance,
    JointPositionController,
    RadialPotentialField,
)
from wbc.robot_model import RobotModel
from wbc.scenes import SCENES
from wbc.scenes.acceleration_tsid import AccelerationTSIDScene
from wbc.solvers import SOLVERS
from wbc.solvers.qp import QPSolver
from wbc.spec import ControllerSpec, SpecError
from wbc.standing import FEET, HAND_KP, standing_spec
from wbc.tasks import CartesianTask, JointTask

STATES = 20


def hand_assembled_live(robot, frames, root, scene_name, solver_name, rate_hz):
    """The live loop's controller assembled by hand from the classes (no ControllerSpec).

    Per driven frame a pose task (the robot spec's axes), one relative task per pair,
    a radial field per frame and a posture; a floating base on acceleration level also
    gets the CoM, the pelvis orientation and the joint-limit avoidance.
    """
    actuation = scene_name.startswith("actuation_")
    model = ActuationModel(robot) if actuation else RobotModel(robot)
    if actuation:  # a closed-loop arm's model reads its actuators (6.3.2)
        model.update_actuators(robot.q0[robot.actuated_q], q_guess=robot.q0)
    world_M_root = model.relative_pose("world", root)
    tasks = {}
    for f in frames:  # the robot spec's driven_tasks weigh a hand's axes (a 5-dof arm)
        weights, ref = robot.driven_task(f)
        tasks[f"{root}~{f}"] = CartesianTask(f"{root}~{f}", root, f, ref, weights=weights)
    for a, b in itertools.combinations(frames, 2):
        tasks[f"{a}~{b}"] = CartesianTask(f"{a}~{b}", a, b, weights=0.0)
    avoid = {
        f: CartesianTask(f"avoid~{f}", root, f, weights=[10.0] * 3 + [0.0] * 3) for f in frames
    }
    # a robot's spec may stiffen the posture of a heavy humanoid's legs (Talos)
    defaults = robot.spec.controller if robot.spec is not None else None
    posture_w = 1e-3
    if defaults is not None and defaults.posture_weights:
        posture_w = [defaults.posture_weight(j, 1e-3) for j in robot.actuated_joints]
    posture_kp = (defaults.posture_kp if defaults is not None else None) or 1.0
    posture = JointTask("posture", robot.actuated_joints, weights=posture_w)
    # closed-loop legs (actuation_tsid) hold the pelvis height, the CoM only across
    legs = scene_name == "actuation_tsid"
    support = robot.floating_base and (scene_name.startswith("acceleration") or legs)
    com = CoMTask("com", [10.0, 10.0, 0.0 if legs else 1.0])
    pelvis_z = 5.0 if legs else 0.0
    pelvis = CartesianTask("world~pelvis", "world", "pelvis", weights=[0, 0, pelvis_z, 5, 5, 5])
    limits = JointTask("limits", robot.actuated_joints, weights=20.0)
    # a driven pelvis (the legs') is the frame's own task
    extra = [t for t in (com, pelvis, limits) if t.name not in tasks] if support else []
    all_tasks = [*tasks.values(), *avoid.values(), posture, *extra]
    cls = SCENES[scene_name]
    if scene_name in ("velocity_qp", "actuation_velocity"):
        scene = cls(model, all_tasks, dt=1.0 / rate_hz)
    elif scene_name in ("acceleration_tsid", "actuation_tsid"):
        scene = cls(model, all_tasks, contacts=list(robot.contact_frames))
    else:
        scene = cls(model, all_tasks)
    velocity = scene.level == "velocity"
    accel_kp = 100.0 if robot.floating_base else 16.0
    max_accel = [5.0, 5.0, 5.0, 15.0, 15.0, 15.0]
    bindings = []
    for t in tasks.values():
        if velocity:
            ctrl = CartesianPositionController(kp=4.0, max_output=[0.5, 0.5, 0.5, 1.5, 1.5, 1.5])
        else:
            ctrl = CartesianAccelerationController(kp=accel_kp, max_output=max_accel)
        bindings.append(CartesianBinding(t, ctrl, model))
    centre = world_M_root.actInv(np.array([0.0, 0.0, -100.0]))
    for t in avoid.values():
        field = RadialPotentialField(kp=1.0, influence_distance=0.15, max_output=0.5)
        if velocity:
            bindings.append(PotentialFieldBinding(t, field, model, center=centre))
        else:
            bindings.append(AccelerationFieldBinding(t, field, model, center=centre, damping=8.0))
    n = len(robot.actuated_joints)
    if velocity:
        pc = JointPositionController(n, kp=1.0)
    else:
        pc = JointAccelerationController(n, kp=posture_kp)
    bindings.append(JointBinding(posture, pc, model, target=robot.q0[robot.actuated_q]))
    if support:
        lo, hi = robot.position_limits
        # 0.15 rad; a tenth of the stroke on the legs' linear ankle actuators
        kinds = [
            robot.model.joints[robot.model.getJointId(j)].shortname() for j in robot.actuated_joints
        ]
        influence = np.where([k.startswith("JointModelP") for k in kinds], 0.1 * (hi - lo), 0.15)
        pelvis_binding = CartesianBinding(
            pelvis, CartesianAccelerationController(kp=100.0, max_output=max_accel), model
        )
        bindings += [
            CoMBinding(com, CoMPositionController(kp=100.0), model),
            *([pelvis_binding] if pelvis in extra else []),
            AccelerationLimitBinding(
                limits,
                JointLimitAvoidance(lo, hi, kp=1.0, influence_distance=influence),
                model,
                kv=20.0,
            ),
        ]
    return model, scene, SOLVERS[solver_name](), bindings


def hand_assembled_standing(robot, hands):
    """The standing controller as learning.demonstrator.humanoid assembled it by hand."""
    model = RobotModel(robot)
    model.update(robot.q0)
    joints = robot.actuated_joints
    leg = np.array([any(k in j for k in ("hip", "knee", "ankle")) for j in joints])
    waist = np.array([j.startswith("waist") for j in joints])
    posture_w = np.where(leg, 0.1, np.where(waist, 1.0, 0.02))
    com = CoMTask("com", [10.0, 10.0, 1.0])
    torso = CartesianTask("torso", "world", "torso", weights=[0, 0, 0, 5, 5, 5])
    hand_tasks = [CartesianTask(h, "world", h, "world", weights=1.0) for h in hands]
    posture = JointTask("posture", list(joints), weights=posture_w)
    limits = JointTask("limits", list(joints), weights=20.0)
    scene = AccelerationTSIDScene(
        model,
        [com, torso, *hand_tasks, posture, limits],
        contacts=FEET,
        reduced=True,
        contact_gains=(400.0, 40.0),
    )
    lo, hi = robot.position_limits
    bindings = [
        CoMBinding(com, CoMPositionController(kp=100.0), model),
        CartesianBinding(torso, CartesianAccelerationController(kp=100.0), model),
        *[
            CartesianBinding(t, CartesianAccelerationController(kp=HAND_KP), model)
            for t in hand_tasks
        ],
        JointBinding(
            posture,
            JointAccelerationController(posture.dim, kp=50.0),
            model,
            target=robot.q0[robot.actuated_q],
        ),
        AccelerationLimitBinding(
            limits, JointLimitAvoidance(lo, hi, kp=1.0, influence_distance=0.15), model
        ),
    ]
    return model, scene, QPSolver(eps_abs=1e-6), bindings


def random_states(robot, rng, n, spread):
    lo, hi = robot.position_limits
    for _ in range(n):
        q = robot.q0.copy()
        qa = q[robot.actuated_q] + rng.uniform(-spread, spread, len(lo))
        q[robot.actuated_q] = np.clip(qa, lo, hi)
        qd = np.zeros(robot.nv)
        qd[robot.actuated_v] = rng.uniform(-0.3, 0.3, len(lo))
        yield q, qd


def assert_same_problem(p1, p2) -> None:
    """The two problems hold the same numbers, bit for bit (levels and constraints)."""
    for l1, l2 in zip(p1.levels, p2.levels, strict=True):
        for name in ("A", "b", "w"):
            np.testing.assert_array_equal(getattr(l1, name), getattr(l2, name))
    for name, value in vars(p1).items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(value, getattr(p2, name), err_msg=name)


def assert_same_solutions(robot, built, hand, spread=0.3, seed=0, tol=1e-9):
    """Equal problems (bit for bit), and solutions equal to ``tol`` (relative when > 1).

    Both solvers must solve every problem (no least-squares fallback), so equal answers
    are the QP's, not the fallback's.
    """
    model, scene, solver, bindings = hand
    rng = np.random.default_rng(seed)
    worst = 0.0
    for q, qd in random_states(robot, rng, STATES, spread):
        if isinstance(model, ActuationModel):  # closed loops, actuation velocities
            model.update_actuators(q[robot.actuated_q], qd[model.u_index], q_guess=robot.q0)
            q, qd = model.q.copy(), qd[model.u_index]
        model.update(q, qd)
        for b in bindings:
            b.update(model, scene.level)
        problem = scene.build_problem()
        built.model.update(q, qd)
        assert built.update_references() == []
        built_problem = built.scene.build_problem()
        assert_same_problem(problem, built_problem)
        x_hand = solver.solve(problem)
        x_spec = built.solver.solve(built_problem)
        assert not solver.info.fallback and not built.solver.info.fallback
        assert np.isfinite(x_hand).all()
        scale = max(1.0, float(np.abs(x_hand).max()))
        worst = max(worst, float(np.abs(x_spec - x_hand).max()) / scale)
    assert worst <= tol, worst


def _example_archives() -> list[Path]:
    folder = Path(str(resources.files("sessions") / "examples"))
    return sorted([*folder.glob("*.wbcs"), *folder.glob("arms/*.wbcs")])


def test_every_example_session_has_a_shipped_spec():
    assert {p.stem for p in _example_archives()} <= set(specs.names())
    assert len(_example_archives()) >= 4


@pytest.mark.parametrize("archive", _example_archives(), ids=lambda p: p.stem)
def test_the_example_session_spec_builds_todays_live_controller(robot_cache, archive):
    with zipfile.ZipFile(archive) as zf:
        session = json.loads(zf.read("manifest.json"))["session"]
    robot = robot_cache(session["robot"])
    root = session_root(robot, session["task_frames"])
    scene, solver = initial_controller(robot)
    spec = specs.load(archive.stem)
    # the shipped YAML is the controller the live loop makes for this session today
    # (``wbc-studio make-examples`` writes it)
    assert spec == example_spec(archive), f"wbc/specs/{archive.stem}.yaml is not today's"
    assert (spec.scene.type, spec.solver.type) == (scene, solver)
    built = build(spec, robot)
    hand = hand_assembled_live(robot, list(robot.driven_frames), root, scene, solver, 250.0)
    assert [t.name for t in built.scene.tasks] == [t.name for t in hand[1].tasks]
    # a floating base stands on its soles only near the default posture
    spread = 0.05 if robot.floating_base else 0.3
    assert_same_solutions(robot, built, hand, spread=spread)


@pytest.mark.parametrize("scene,solver", [("velocity", "hls"), ("acceleration", "qp")])
def test_the_example_spec_on_other_scenes_equals_the_hand_assembly(dual_panda, scene, solver):
    spec = specs.load("rotate_object").replace(scene={"type": scene}, solver={"type": solver})
    built = build(spec, dual_panda)
    hand = hand_assembled_live(
        dual_panda, ["left_hand", "right_hand"], "base", scene, solver, 250.0
    )
    assert_same_solutions(dual_panda, built, hand, seed=1)


def test_the_standing_spec_builds_the_standing_controller(g1):
    hands = ("left_hand", "right_hand")
    built = build(standing_spec(g1, hands, 250.0), g1)
    # the soles rest on the floor only near the default posture: small perturbations
    hand = hand_assembled_standing(g1, hands)
    assert_same_solutions(g1, built, hand, spread=0.05, seed=2)


def test_yaml_and_json_round_trip(tmp_path):
    spec = specs.load("rotate_object")
    assert ControllerSpec.from_yaml(spec.to_yaml()) == spec
    assert ControllerSpec.from_json(spec.to_json()) == spec
    path = tmp_path / "c.json"
    path.write_text(spec.to_json())
    assert ControllerSpec.from_file(path) == spec


def edited(data: dict, path: list, value) -> dict:
    """``data`` with its item at ``path`` (keys and list indices) set to ``value``, in place."""
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


def _edit(spec: ControllerSpec, path: list, value) -> dict:
    return edited(spec.to_dict(), path, value)


@pytest.mark.parametrize(
    "path,value,field,reason",
    [
        (["tasks", 2, "weights"], [1.0, 1.0, 1.0], "tasks[2].weights", "expected 6 values, got 3"),
        (["tasks", 0, "priority"], -1, "tasks[0].priority", "greater than or equal to 0"),
        (["tasks", 1, "activation"], 1.5, "tasks[1].activation", "less than or equal to 1"),
        (["tasks", 0, "type"], "wrench", "tasks[0].type", "'cartesian'"),
        (["tasks", 0, "tip"], "base", "tasks[0].tip", "same frame"),
        (["tasks", 0, "controller", "type"], "com", "tasks[0].controller.type", "not cartesian"),
        (["tasks", 0, "controller", "velocity", "kp"], -1.0, "tasks[0].controller.velocity.kp",
         "non-negative"),
        (["scene", "type"], "levitation", "scene.type", "'velocity'"),
        (["solver", "type"], "simplex", "solver.type", "'hls'"),
        (["tasks", 3, "colour"], "red", "tasks[3].colour", "Extra inputs"),
        (["tasks", 1, "name"], "base~left_hand", "tasks[1].name", "duplicate"),
    ],
)  # fmt: skip
def test_validation_names_the_field(path, value, field, reason):
    spec = specs.load("rotate_object")
    with pytest.raises(SpecError) as err:
        ControllerSpec.from_dict(_edit(spec, path, value))
    assert err.value.field == field, err.value
    assert reason in err.value.reason, err.value


@pytest.mark.parametrize(
    "path,value,field,reason",
    [
        (["tasks", 2, "tip"], "nose", "tasks[2].tip", "nose"),
        (["tasks", 5, "joints"], ["elbow"], "tasks[5].joints", "'elbow' is not a joint"),
        (["tasks", 5, "weights"], [1.0, 2.0], "tasks[5].weights", "expected 18 values, got 2"),
        (["contacts"], ["left_sole"], "contacts[0]", "left_sole"),
        (["scene", "settings"], {"speed": 3}, "scene.settings.speed", "no setting 'speed'"),
        (["solver", "settings"], {"tol": 3}, "solver.settings.tol", "no setting 'tol'"),
        (["robot"], "panda", "robot", "the robot is 'dual_panda'"),
    ],
)
def test_build_refuses_what_the_robot_lacks(dual_panda, path, value, field, reason):
    spec = ControllerSpec.from_dict(_edit(specs.load("rotate_object"), path, value))
    with pytest.raises(SpecError) as err:
        build(spec, dual_panda)
    assert err.value.field == field, err.value
    assert reason in err.value.reason, err.value


def test_a_scene_level_without_gains_is_refused(dual_panda):
    spec = specs.load("rotate_object")
    data = spec.to_dict()
    del data["tasks"][0]["controller"]["acceleration"]
    spec = ControllerSpec.from_dict(data).replace(scene={"type": "acceleration"})
    with pytest.raises(SpecError) as err:
        build(spec, dual_panda)
    assert err.value.field == "tasks[0].controller.acceleration"


def test_bindings_take_typed_references(dual_panda):
    built = build(specs.load("rotate_object"), dual_panda)
    b = built.binding("base~left_hand")
    pose = b.target.copy()
    pose.translation += np.array([0.05, 0.0, 0.0])
    b.set_reference(PoseReference(pose=pose))
    np.testing.assert_allclose(b.target.translation, pose.translation, atol=0.0)
    with pytest.raises(ValueError, match="takes a PoseReference"):
        b.set_reference(np.zeros(6))
    with pytest.raises(ValueError, match="target twist"):
        b.set_reference(PoseReference(twist=[np.nan] * 6))

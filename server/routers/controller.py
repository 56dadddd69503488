"""``/api/controller``: the live robot, its targets, tasks, scene and solver, obstacle."""

from __future__ import annotations

from dataclasses import asdict
from typing import Annotated

import pinocchio as pin
from fastapi import APIRouter, Query

from .. import schemas as S
from ..deps import ServicesDep, StudioDep
from ..studio import Studio
from .common import ERRORS, stats_out

router = APIRouter(prefix="/api/controller", tags=["controller"])


def pose_out(m: pin.SE3) -> S.TargetOut:
    """A pose as position and quaternion (w, x, y, z)."""
    q = pin.Quaternion(m.rotation)
    return S.TargetOut(position=m.translation.tolist(), wxyz=[q.w, q.x, q.y, q.z])


def controller_out(st: Studio) -> S.ControllerOut:
    """The live robot's state, targets and loop figures."""
    loop = st.loop
    t, q, v = loop.state()
    poses = loop.poses()
    s = loop.stats()
    return S.ControllerOut(
        robot=st.robot_name,
        time=t,
        q=q.tolist(),
        qd=v.tolist(),
        driven_frames=loop.frames,
        targets={f: pose_out(m) for f, m in loop.targets().items()},
        poses={f: pose_out(m) for f, m in poses.items()},
        playing=loop.playing,
        obstacle=None if loop.obstacle is None else loop.obstacle.tolist(),
        controller=loop.controller_name,
        scene=loop.scene_name,
        solver=loop.solver_name,
        torque_mode=loop.torque_mode,
        task_weights=loop.task_weights(),
        stats=stats_out(s),
    )


@router.get("", response_model=S.ControllerOut)
def get_controller(st: StudioDep) -> S.ControllerOut:
    """State of the live robot: joints, end-effector targets and poses, loop figures."""
    return controller_out(st)


@router.get("/timing", response_model=S.LoopTimingOut)
def get_timing(
    services: ServicesDep, since: Annotated[int, Query(ge=0, description="first cycle")] = 0
) -> S.LoopTimingOut:
    """How the loop kept its deadlines: cycles on time, start jitter, compute time."""
    return S.LoopTimingOut(**asdict(services.live.timing(since)))


@router.get("/scenes", response_model=list[S.ControllerChoiceOut])
def list_controller_choices(services: ServicesDep) -> list[S.ControllerChoiceOut]:
    """Every live scene with every solver, and whether it fits the live robot (why not)."""
    return [S.ControllerChoiceOut(**asdict(c)) for c in services.live.controller_choices()]


@router.put("/scene", response_model=S.ControllerOut, responses=ERRORS)
def put_controller_scene(
    body: S.ControllerChoiceIn, services: ServicesDep, st: StudioDep
) -> S.ControllerOut:
    """Switch the live scene and/or solver between two control cycles.

    Targets and task settings carry over; torque-level scenes drive the simulation in
    torque mode. A combination that does not fit the robot is a 422 with the reason.
    """
    services.live.set_controller(body.scene, body.solver)
    return controller_out(st)


@router.put("/targets/{frame}", response_model=S.TargetOut, responses=ERRORS)
def put_target(frame: str, body: S.TargetIn, services: ServicesDep) -> S.TargetOut:
    """Move an end-effector target; the robot follows."""
    return pose_out(services.live.set_target(frame, body.position, body.wxyz))


@router.put("/obstacle", response_model=S.ControllerOut, responses=ERRORS)
def put_obstacle(body: S.ObstacleIn, services: ServicesDep, st: StudioDep) -> S.ControllerOut:
    """Place the spherical obstacle; the hands keep away from it (potential fields, 5.1–5.3)."""
    services.obstacles.place(body.position)
    return controller_out(st)


@router.delete("/obstacle", response_model=S.ControllerOut)
def delete_obstacle(services: ServicesDep, st: StudioDep) -> S.ControllerOut:
    """Remove the obstacle."""
    services.obstacles.remove()
    return controller_out(st)


@router.get("/tasks", response_model=list[S.TaskOut])
def list_tasks(services: ServicesDep) -> list[S.TaskOut]:
    """The live scene's tasks: type, frames or joints, weights, priority, activation."""
    return [S.TaskOut(**t) for t in services.live.describe_tasks()]


@router.patch("/tasks/{name}", response_model=S.TaskOut, responses=ERRORS)
def patch_task(name: str, body: S.TaskPatch, services: ServicesDep) -> S.TaskOut:
    """Change a task's weights or activation while the robot runs."""
    return S.TaskOut(**services.live.set_task(name, body.weights, body.activation))


@router.post("/reset", response_model=S.ControllerOut)
def reset_controller(services: ServicesDep, st: StudioDep) -> S.ControllerOut:
    """Put the robot back to its default posture."""
    services.live.reset()
    return controller_out(st)

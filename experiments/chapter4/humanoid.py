"""Experiment ``humanoid``: ProMP task constraints on the standing ``g1`` (fig. 4.13).

(a) Wipe Whiteboard with the left arm, clockwise: trained on board angles 40°,
    60°, 80° (W11, W13, W15), reproduced for 50° and 70° (W12, W14).
(b) Place Object with the left arm: trained on table heights 0.80, 0.83,
    0.87 m (P12, P13, P15), reproduced for 0.85 m (P14).

The hierarchical ProMP model (4.11, 4.12) predicts the constraints; the
reproduced world → hand poses are then executed in closed loop by the same
controller the demonstrator uses: the robot stands freely on its two feet
(floating base free in MuJoCo), balanced by the torque-mode
:class:`~wbc.standing.StandingController` (CoM task, soles as
rigid contacts with friction and centre-of-pressure limits; 2.16, 4.13). The
CoM's ground projection is checked to stay inside the support polygon, with a
margin, all along, and the soles not to slip.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from learning.demonstrator import family
from learning.demonstrator.runner import CONTROL_HZ, Demonstrator, _twist

from . import common
from .execution import poses_from_vector

CASES = (
    ("wipe_whiteboard", ("W11", "W13", "W15"), ("W12", "W14")),
    ("place_object", ("P12", "P13", "P15"), ("P14",)),
)
QUICK_CASES = (
    ("wipe_whiteboard", ("W11", "W15"), ("W13",)),
    ("place_object", ("P12", "P15"), ("P14",)),
)
PAIR = "world-left_hand"
#: smallest accepted distance of the CoM projection inside the support polygon (m)
COM_MARGIN = 0.01
#: largest accepted horizontal sole displacement (m)
MAX_SLIP = 0.002


def execute(
    dem: Demonstrator,
    names: list[str],
    x: np.ndarray,
    duration: float,
    context_id: str,
    rng: np.random.Generator,
) -> dict[str, float]:
    """Track the reproduced world → hand poses on the simulated robot; return figures.

    The objects of the context's plan (sponge, box, bar) are attached as in the
    demonstrations; the plan's own path is not used.

    Returns:
        ``com_margin``: smallest distance of the CoM projection inside the support
        polygon (m); ``tracking_error``: largest left-hand position error (m);
        ``foot_slip``: largest horizontal sole displacement (m); ``com_deviation``:
        largest horizontal CoM distance from its target (m); ``fallbacks``: solver
        fallbacks.
    """
    fam = dem.family
    values = fam.schema.validate(fam.context(context_id))
    plan = fam.plan(values, dem.home, rng)
    k_left = names.index("world-left_hand/x") // 6
    k_right = names.index("world-right_hand/x") // 6
    grid = np.linspace(0.0, 1.0, len(x))

    def targets(s: float) -> dict[str, pin.SE3]:
        row = np.array([np.interp(s, grid, x[:, j]) for j in range(x.shape[1])])
        poses = poses_from_vector(row)
        out = {"left_hand": poses[k_left], "right_hand": poses[k_right]}
        out.update(plan.holds)  # a hand on a bar stays on it
        return out

    for body, pose in plan.static_poses.items():
        dem.place_fixed(body, pose)
    start = targets(0.0)
    q = dem.reach(start)
    dem.sim.reset(q)
    for c in plan.carriers:
        held = start[next(iter(c.grasps))]
        c.path = lambda s, p=held: p
    dem.attach_objects(plan)
    dem.loop = dem.make_loop()
    dem.loop.reset_reference()
    dem.standing.hold(q, dem.home_com[:2])
    feet0 = dem.feet()
    dt = 1.0 / CONTROL_HZ
    steps = int(round(duration / dt))
    margin, err, slip, com_dev = np.inf, 0.0, 0.0, 0.0
    prev = start
    for k in range(steps + int(0.3 * CONTROL_HZ)):
        s = min(1.0, k / steps)
        cur = targets(s)
        nxt = targets(min(1.0, (k + 1) / steps))
        dem._set_targets(cur, {h: _twist(cur[h], nxt[h], dt) for h in cur}, dem.track)
        dem.loop.step()
        margin = min(margin, dem.support_margin())
        slip = max(slip, float(np.abs(dem.feet() - feet0).max()))
        com_dev = max(com_dev, float(np.linalg.norm(dem.standing.com_binding.error[:2])))
        err = max(
            err,
            float(
                np.linalg.norm(
                    dem.sim.frame_pose("left_hand").translation - prev["left_hand"].translation
                )
            ),
        )
        prev = cur
    return {
        "com_margin": float(margin),
        "tracking_error": err,
        "foot_slip": slip,
        "com_deviation": com_dev,
        "fallbacks": float(dem.loop.fallback_count),
    }


@common.single_threaded
def run(out_dir: Path, quick: bool = False) -> dict:
    """Write ``humanoid.png``; metrics: MAE per task, CoM margin in closed loop."""
    out_dir = Path(out_dir)
    n = 2 if quick else 10
    metrics, checks = {}, {}
    fig, axes = common.figure(2, 3, (12, 6.0))
    margins, slips, fallbacks = [], [], 0.0
    for row, (fam_name, train_c, test_c) in enumerate(QUICK_CASES if quick else CASES):
        contexts = train_c + test_c
        data, index = common.load_set(fam_name, contexts, n)
        train = np.concatenate([index[c] for c in train_c])
        model = common.promp_model(n_components=len(train_c), n_basis=15).fit_set(
            common.thin(data.subset(train))
        )
        cols = common.position_columns(data.names, (PAIR,))
        all_cols = common.position_columns(data.names)
        dem = Demonstrator(family(fam_name))
        for k, var in enumerate("xyz"):
            ax = axes[row][k]
            j = data.names.index(f"{PAIR}/{var}")
            for c in train_c:
                ax.plot(data.t, data.x[index[c], :, j].mean(axis=0), color="tab:blue", lw=1.5)
            ax.set_title(f"{fam_name} left hand {var}")
        for c in test_c:
            ref = data.x[index[c]].mean(axis=0)
            rep = model.reproduce(data.kappa[index[c][0]], x0=ref[0])
            for k, var in enumerate("xyz"):
                j = data.names.index(f"{PAIR}/{var}")
                axes[row][k].plot(data.t, ref[:, j], color="0.6", lw=2.5, zorder=0)
                axes[row][k].plot(np.linspace(0, 1, len(rep.x)), rep.x[:, j], "--", color="tab:red")
            metrics[f"mae_{c}_m"] = common.metric(
                common.mae(rep.x, ref, cols), "m", "figure only (fig. 4.13)"
            )
            metrics[f"mae_{c}_all_m"] = common.metric(common.mae(rep.x, ref, all_cols), "m")
            duration = float(np.mean(data.durations[index[c]]))
            res = execute(dem, data.names, rep.x, duration, c, np.random.default_rng(0))
            metrics[f"com_margin_{c}_m"] = common.metric(res["com_margin"], "m")
            metrics[f"tracking_error_{c}_m"] = common.metric(res["tracking_error"], "m")
            metrics[f"foot_slip_{c}_m"] = common.metric(res["foot_slip"], "m")
            metrics[f"com_deviation_{c}_m"] = common.metric(res["com_deviation"], "m")
            margins.append(res["com_margin"])
            slips.append(res["foot_slip"])
            fallbacks += res["fallbacks"]
    common.save(fig, out_dir, "humanoid.png")
    maes = [v["value"] for k, v in metrics.items() if k.startswith("mae_") and "_all" not in k]
    metrics["mae_m"] = common.metric(float(np.mean(maes)), "m")
    metrics["com_margin_min_m"] = common.metric(float(min(margins)), "m")
    metrics["foot_slip_max_m"] = common.metric(float(max(slips)), "m")
    metrics["solver_fallbacks"] = common.metric(fallbacks, "count")
    checks["mae_below_2cm"] = float(np.mean(maes)) <= 0.02
    checks["com_inside_support_polygon"] = min(margins) > COM_MARGIN
    checks["feet_do_not_slip"] = max(slips) < MAX_SLIP
    return {"metrics": metrics, "checks": checks}

"""What the tree's ``setup()`` hands its behaviours besides the drivers: the shared services.

Each service is built once per session from the config and given to every behaviour that
uses it (``tree.setup(cell=..., model=..., **planning_services(cfg, method), **make_solvers(cfg))``):

- ``planner``: the :class:`~bt_grasp.scene.ScenePlanner` (the CLI's ``--method`` chooses it);
- ``calibration``: the :class:`~bt_grasp.calibration.PixelCalibration` of the cell;
- ``drop_zones``: where an object that leaves the fingers lands safely
  (:class:`~bt_grasp.attempts.DropZones`: the belt the camera sees, the bin);
- ``solver`` and ``solver_direct``: the IK solvers (:func:`make_solvers`);
- ``tactile_model``: the post-close tactile model (:func:`tactile_services`), None when off.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from bt_grasp.attempts import DropZones
from bt_grasp.calibration import PixelCalibration
from bt_grasp.config import CellConfig
from bt_grasp.scene import ScenePlanner
from bt_grasp.vocabulary import METHOD_NOVEL


def planning_services(
    cfg: CellConfig, method: str = METHOD_NOVEL, calibration: PixelCalibration | None = None
) -> dict[str, Any]:
    """The grasp planner (with its method) and the calibration it maps grasps with (default:
    the config's; the simulated cell's session may believe another, bt_grasp.cell_errors)."""
    planner = ScenePlanner(cfg, method, calibration)
    zones = DropZones.of_cell(
        planner.calibration, cfg.perception.roi_px, cfg.tree.place_position_m, cfg.tree.place_spread_m
    )
    return {
        "planner": planner,
        "calibration": planner.calibration,
        "drop_zones": zones,
        **tactile_services(cfg),
    }


def tactile_services(cfg: CellConfig) -> dict[str, Any]:
    """``tactile_model``: ``stability.tactile_model``'s model ("bundled": the package's; "off": None)."""
    from bt_grasp.grasp_models import KIND_TACTILE, GraspModel, bundled_tactile_model

    which = cfg.stability.tactile_model
    if which == "off":
        return {"tactile_model": None}
    model = bundled_tactile_model() if which == "bundled" else GraspModel.load(which, KIND_TACTILE)
    return {"tactile_model": model}


def make_solvers(cfg: CellConfig) -> dict[str, Any]:
    """The IK solvers the behaviours share: ``solver`` (restarts as configured) and
    ``solver_direct`` (no restarts: the first, cheap try; the recovery adds the restarts)."""
    from bt_grasp.kinematics import IKSolver
    from bt_grasp.robot_model import load_panda_arm

    arm = load_panda_arm(cfg.real.arm)  # the FR3's joint limits when the arm is an FR3
    direct = dataclasses.replace(cfg.kinematics, max_restarts=0)
    return {"solver": IKSolver(arm, cfg.kinematics), "solver_direct": IKSolver(arm, direct)}

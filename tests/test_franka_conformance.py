"""The stand-ins and fakes against the REAL libraries' surfaces, and franky's execution measured.

* Every public name of a stand-in (drivers/testing/franka_standins.py) or fake
  (drivers/testing/fake_franka.py) exists on the real class, except the stand-in's declared
  test hooks, which no driver calls (its source is scanned): an invented API fails here, not on
  the first run on hardware. Skipped, saying why, when a library is not installed.
* The planner's own pick motions (FR3 limits), sent through FrankyArm and executed the way
  franky executes them (one Ruckig profile per waypoint, re-enacted with Ruckig): the straight
  descent stays within 1 mm of its line and the joint motion takes the planned time.
"""

import importlib
import importlib.util
import inspect
import re
from pathlib import Path

import numpy as np
import pytest

from bt_grasp.config import CellConfig
from bt_grasp.drivers.testing import fake_franka, franka_standins

DRIVERS = Path(__file__).resolve().parents[1] / "drivers" / "real"
PATH_TOLERANCE_M = 1e-3  # the bound for the executed straight segments
DURATION_RTOL = 0.01  # a JointMotion to the goal reproduces the planned profile
BLEND_PACE_RTOL = 0.05  # franky's waypoint to the blend's join targets zero acceleration there


def _real(name: str):
    if importlib.util.find_spec(name) is None:
        pytest.skip(f"{name} is not installed: `pip install -e '.[test]'` brings it (CI has it)")
    return importlib.import_module(name)


def _public(obj) -> set[str]:
    return {n for n in dir(obj) if not n.startswith("_")}


def _driver_source() -> str:
    return "".join(p.read_text() for p in DRIVERS.glob("franka*.py"))


def _check(stand_in: type, real: type) -> None:
    hooks = getattr(stand_in, "TEST_HOOKS", frozenset())
    invented = _public(stand_in) - _public(real) - hooks - {"TEST_HOOKS"}
    assert not invented, f"{stand_in.__name__} offers names {real.__name__} lacks: {sorted(invented)}"
    src = _driver_source()
    # The drivers hold the network object as self._panda / self._robot (and `panda`/`robot`).
    used = sorted(h for h in hooks if re.search(rf"(?:panda|robot)\.{h}\b", src) and h not in _public(real))
    assert not used, f"the drivers call test hooks of {stand_in.__name__}: {used}"


def test_panda_stand_ins_offer_only_names_the_real_panda_py_has():
    panda_py = _real("panda_py")
    importlib.import_module("panda_py.controllers")
    lf = panda_py.libfranka
    _check(franka_standins.PandaStandIn, panda_py.Panda)
    _check(franka_standins.PandaContextStandIn, panda_py.PandaContext)
    _check(franka_standins.LibfrankaRobotStandIn, lf.Robot)
    _check(franka_standins.RobotStateStandIn, lf.RobotState)
    _check(franka_standins.ErrorsStandIn, lf.Errors)
    _check(fake_franka.JointPosition, panda_py.controllers.JointPosition)
    _check(fake_franka.TorqueController, panda_py.controllers.TorqueController)
    assert set(fake_franka._RealtimeConfig.__members__) == set(lf.RealtimeConfig.__members__)
    assert set(fake_franka._RobotMode.__members__) == set(lf.RobotMode.__members__)


def test_a_bare_import_panda_py_does_not_load_the_controllers_so_the_driver_imports_them():
    import subprocess
    import sys

    _real("panda_py")
    code = (
        "import panda_py; loaded = hasattr(panda_py, 'controllers');"
        "from bt_grasp.config import RealConfig;"
        "from bt_grasp.drivers.real.franka_panda import PandaPyArm;"
        "from bt_grasp.drivers.testing.franka_standins import PandaStandIn, factory;"
        "arm = PandaPyArm(RealConfig(realtime_enforce=False), module=panda_py,"
        " robot_factory=factory(PandaStandIn, panda_py)); arm.connect();"
        "print(loaded, arm._controllers.__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.split() == ["False", "panda_py.controllers"], out.stderr


def test_franky_stand_ins_offer_only_names_the_real_franky_has():
    franky = _real("franky")
    _check(franka_standins.FrankyRobotStandIn, franky.Robot)
    _check(franka_standins.DynamicsLimitStandIn, franky.VectorDynamicsLimit)
    _check(franka_standins.JointStateStandIn, franky.JointState)
    _check(franka_standins.FrankyRobotStateStandIn, franky.RobotState)
    _check(franka_standins.ErrorsStandIn, franky.Errors)
    assert set(fake_franka._FrankyRobotMode.__members__) == set(franky.RobotMode.__members__)
    for name in (
        "JointState",
        "JointWaypoint",
        "JointWaypointMotion",
        "JointMotion",
        "JointStopMotion",
        "RelativeDynamicsFactor",
    ):
        _check(getattr(fake_franka, name), getattr(franky, name))
    # The fake module's names exist in franky, with franky's exception hierarchy: its control
    # errors are franky.Exception, InvalidMotionTypeException is not.
    module_names = {n for n in vars(fake_franka.FakeFranky) if not n.startswith("_")} - {"Robot"}
    assert module_names <= _public(franky)
    assert issubclass(franky.ControlException, franky.Exception)
    assert not issubclass(franky.InvalidMotionTypeException, franky.Exception)
    assert issubclass(fake_franka.ControlException, fake_franka.FrankyException)
    assert not issubclass(fake_franka.InvalidMotionTypeException, fake_franka.FrankyException)


def test_the_errors_stand_in_reads_like_libfrankas_errors():
    panda_py = _real("panda_py")
    real, none = panda_py.libfranka.Errors(), franka_standins.ErrorsStandIn()
    assert (bool(none), repr(none)) == (bool(real), repr(real)) == (False, "[]")
    from bt_grasp.drivers.real.franka import active_errors

    assert active_errors(real) == active_errors(none) == ()
    reflex = franka_standins.ErrorsStandIn("cartesian_reflex")
    assert bool(reflex) and repr(reflex) == '["cartesian_reflex"]'
    assert active_errors(reflex) == ("cartesian_reflex",)


def test_franky_errors_are_every_franky_exception_and_runtime_error():
    franky = _real("franky")
    from bt_grasp.drivers.real.franka_franky import franky_errors

    caught = franky_errors(franky)
    for exc in (
        franky.ControlException,
        franky.NetworkException,
        franky.InvalidMotionTypeException,
        franky.MotionReuseException,
        RuntimeError,
    ):
        assert issubclass(exc, caught), exc
    assert not issubclass(TypeError, caught)  # a wiring bug still raises


def test_the_real_libraries_refuse_an_absent_robot_with_their_own_errors():
    panda_py, franky = _real("panda_py"), _real("franky")
    with pytest.raises(RuntimeError, match="FCI"):
        panda_py.Panda("127.0.0.1")
    with pytest.raises(franky.NetworkException, match="FCI"):
        franky.Robot("127.0.0.1", realtime_config=franky.RealtimeConfig.Ignore)


def test_pick_motions_executed_as_franky_does_stay_on_the_planned_path():
    franky = _real("franky")
    from bt_grasp import motion
    from bt_grasp.drivers.real.franka_franky import FrankyArm, line_deviation_m
    from bt_grasp.kinematics import IKSolver
    from bt_grasp.robot_model import load_panda_arm

    cfg = CellConfig().with_section("real", franka_backend="franky", realtime_enforce=False)
    solver = IKSolver(load_panda_arm(cfg.real.arm), cfg.kinematics)
    q_home = np.array(cfg.motion.home_q_rad)
    make = franka_standins.factory(franka_standins.FrankyRobotStandIn, franky, q_start_rad=q_home)
    arm = FrankyArm(cfg.real, cfg.motion, module=franky, robot_factory=make)
    arm.connect()
    robot = make.robots[0]
    worst_m = 0.0
    try:
        for x, y, yaw in [(0.45, 0.1, 0.3), (0.35, -0.2, -1.0), (0.55, 0.15, 1.2), (0.3, 0.25, 0.0)]:
            plan = motion.plan_pick(solver, arm.state().q_rad, _Grasp(x, y, yaw), cfg.kinematics, cfg.motion)
            assert plan.ok, plan.reason
            for name, traj in (("approach", plan.approach), ("descend", plan.descend), ("lift", plan.lift)):
                arm.start(traj)
                t, qs = robot.executed[-1]
                robot._q, robot._path = qs[-1].copy(), None  # the ideal robot is there now
                assert arm.poll() is arm.poll().SUCCEEDED, (name, arm.state().fault)
                if name == "approach":
                    assert isinstance(robot.moves[-1], franky.JointMotion)
                    assert t[-1] == pytest.approx(traj.duration_s, rel=DURATION_RTOL)
                    continue
                assert type(robot.moves[-1]) is franky.JointWaypointMotion
                tcp = np.array([solver.fk(q)[0] for q in np.vstack([traj.q_rad[:1], qs, traj.q_rad[-1:]])])
                worst_m = max(worst_m, line_deviation_m(tcp))
            # The carry is planned slower than a free move (the carry's scales): franky, which
            # re-plans a joint motion itself, must take as long as the plan, not the config's
            # free moves' time.
            place = motion.plan_place(solver, arm.state().q_rad, cfg.tree.place_position_m, yaw, cfg.motion)
            assert place.ok, place.reason
            arm.start(place.trajectory)
            t, qs = robot.executed[-1]
            robot._q, robot._path = qs[-1].copy(), None
            assert arm.poll() is arm.poll().SUCCEEDED
            assert isinstance(robot.moves[-1], franky.JointMotion)
            assert t[-1] == pytest.approx(place.trajectory.duration_s, rel=DURATION_RTOL)
            arm.start(
                motion.plan_joint_motion(
                    arm.state().q_rad,
                    q_home,
                    cfg.motion,
                    limits=motion.JointLimits.of_solver(cfg.motion, solver),
                )
            )
            robot._q, robot._path = robot.executed[-1][1][-1].copy(), None
            assert arm.poll() is arm.poll().SUCCEEDED
    finally:
        arm.disconnect()
    print(f"worst TCP distance from the planned straight segments: {worst_m * 1e3:.3f} mm")
    assert worst_m <= PATH_TOLERANCE_M


class _Grasp:
    def __init__(self, x: float, y: float, yaw: float) -> None:
        self.x_m, self.y_m, self.yaw_rad = x, y, yaw


def test_stand_in_classes_are_documented_with_their_models():
    for cls in (franka_standins.PandaStandIn, franka_standins.FrankyRobotStandIn):
        assert inspect.getdoc(cls)


def test_the_approach_run_on_into_the_descent_executed_as_franky_does_goes_down_its_line():
    # The blended trajectory (bt_grasp.blend) is no point-to-point motion: franky receives it as
    # waypoints. Its descent, after the point above the grasp, must still be straight.
    franky = _real("franky")
    from bt_grasp import motion
    from bt_grasp.drivers.real.franka_franky import FrankyArm
    from bt_grasp.kinematics import IKSolver
    from bt_grasp.robot_model import load_panda_arm

    cfg = CellConfig().with_section("real", franka_backend="franky", realtime_enforce=False)
    solver = IKSolver(load_panda_arm(cfg.real.arm), cfg.kinematics)
    q_home = np.array(cfg.motion.home_q_rad)
    z_above = motion.pick_heights_m(cfg.kinematics)[0]
    worst_m, slowest = 0.0, 0.0
    for x, y, yaw in [(0.45, 0.1, 0.3), (0.35, -0.2, -1.0), (0.55, 0.15, 1.2), (0.3, 0.25, 0.0)]:
        make = franka_standins.factory(franka_standins.FrankyRobotStandIn, franky, q_start_rad=q_home)
        arm = FrankyArm(cfg.real, cfg.motion, module=franky, robot_factory=make)
        arm.connect()
        try:
            plan = motion.plan_pick(solver, arm.state().q_rad, _Grasp(x, y, yaw), cfg.kinematics, cfg.motion)
            assert plan.ok and plan.approach_descend is not None, plan.reason
            arm.start(plan.approach_descend)
            robot = make.robots[0]
            t, qs = robot.executed[-1]
            assert type(robot.moves[-1]) is franky.JointWaypointMotion
            tcp = np.array([solver.fk(q)[0] for q in qs])
            down = tcp[:, 2] < z_above - cfg.motion.path_tolerance_m
            assert down.any()
            worst_m = max(worst_m, float(np.max(np.hypot(tcp[down, 0] - x, tcp[down, 1] - y))))
            np.testing.assert_allclose(tcp[-1], solver.fk(plan.q_grasp)[0], atol=1e-4)
            slowest = max(slowest, t[-1] / plan.approach_descend.duration_s)
        finally:
            arm.disconnect()
    print(f"worst distance from the descent's line: {worst_m * 1e3:.3f} mm; time {slowest:.3f} of planned")
    assert worst_m <= PATH_TOLERANCE_M
    # At the planned pace (as knots every 50 ms through the approach's curve it ran 6-12 times
    # longer than planned, and 5-43 mm off the line).
    assert slowest <= 1.0 + BLEND_PACE_RTOL

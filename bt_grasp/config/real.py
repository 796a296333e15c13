"""The real cell's section: the drivers in drivers/real/ (one class, as the drivers read it)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from bt_grasp.config.checks import require, require_finite, require_in

# --------------------------------------------------------------------------- real cell
FRANKA_BACKENDS = ("panda_py", "franky")
# The arm the planner's joint limits are for (bt_grasp.robot_model.ARM_LIMITS). "auto": the arm
# the backend's PyPI build drives (panda-python has libfranka 0.9: a Panda; franky-control has
# libfranka 0.21: an FR3).
ARM_MODELS = ("auto", "panda", "fr3")
_ARM_OF_BACKEND = {"panda_py": "panda", "franky": "fr3"}
CAMERA_KINDS = ("folder", "opencv", "genicam")
SERIAL_BAUD_RATES = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, 1000000, 2000000)


@dataclass(frozen=True)
class RealConfig:
    """The real cell's drivers (drivers/real/): Franka arm, tactile gripper board, camera.

    ``franka_backend`` "panda_py" drives a Panda (FER, libfranka < 0.10) through panda-py;
    "franky" drives an FR3 through franky. The serial timings are those of
    docs/serial_protocol.md.
    """

    franka_backend: str = "panda_py"
    arm_model: str = "auto"  # "panda" | "fr3" | "auto" (from the backend); the planner's limits
    robot_host: str = "172.16.0.2"  # the FCI address (Franka's default)
    realtime_enforce: bool = True  # False: run without a real-time kernel (testing only)
    # panda_py: setpoints per second of panda-py's context loop (its examples: 1 kHz, the FCI rate)
    stream_rate_hz: float = 1000.0
    # panda_py: the JointPosition controller's gains (panda-py's defaults), N m / rad and N m s / rad
    joint_stiffness_nm_rad: tuple[float, ...] = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
    joint_damping_nms_rad: tuple[float, ...] = (50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0)
    # The gripper and what it holds, beyond the end effector set in Desk (libfranka set_load):
    # mass, centre of mass in the flange frame, inertia about it (row-major 3 x 3).
    payload_mass_kg: float = 0.0
    payload_com_m: tuple[float, ...] = (0.0, 0.0, 0.0)
    payload_inertia_kg_m2: tuple[float, ...] = (0.0,) * 9
    # franky: a factor (0, 1] on franky's robot-wide relative dynamics; 1 runs the motions as
    # planned, less runs every motion that much slower along the same path (bring-up).
    franky_dynamics_factor: float = 1.0
    # franky: a trajectory that is neither a joint-space line nor a straight TCP segment is
    # sent as waypoints this far apart (the planner makes none such today).
    waypoint_period_s: float = 0.05
    start_tolerance_rad: float = 0.02  # a trajectory must start this close to the arm (per joint)
    goal_tolerance_rad: float = 0.01  # the motion succeeded when the arm is this close at the end
    settle_timeout_s: float = 1.0  # after the trajectory's end, time allowed to reach the goal
    gripper_port: str = "/dev/ttyACM0"
    gripper_baud: int = 115200
    serial_read_timeout_s: float = 0.02  # one bounded read of the I/O thread
    serial_write_timeout_s: float = 0.1
    reply_timeout_s: float = 0.2  # a command unanswered this long is sent again
    command_retries: int = 2  # resends before the command fails
    taxel_stream_period_s: float = 0.01  # the board streams status + taxels this often
    stale_timeout_s: float = 0.5  # no valid frame for this long: fault (hung board, garbage)
    gripper_motion_timeout_s: float = 3.0  # an OPEN/CLOSE not reported finished by then: fault, STOP
    camera_kind: str = "folder"
    camera_source: str = ""  # folder path | device index or video file/URL | GenTL .cti path
    camera_device: str = ""  # genicam: serial number of the camera ("" = the first one)
    camera_loop: bool = False  # folder replay starts again after the last image
    camera_timeout_s: float = 0.5  # one frame wait of a live camera (genicam: the fetch's timeout)

    def __post_init__(self) -> None:
        require_finite(self)
        require(
            self.franka_backend in FRANKA_BACKENDS,
            "franka_backend",
            f"must be one of {', '.join(FRANKA_BACKENDS)}",
        )
        require(bool(self.robot_host.strip()), "robot_host", "must not be empty")
        require(
            self.gripper_baud in SERIAL_BAUD_RATES,
            "gripper_baud",
            f"must be one of {', '.join(map(str, SERIAL_BAUD_RATES))}",
        )
        require(self.camera_kind in CAMERA_KINDS, "camera_kind", f"must be one of {', '.join(CAMERA_KINDS)}")
        # The FCI takes at most one set point per millisecond (1 kHz).
        require_in(self.stream_rate_hz, "stream_rate_hz", 0, 1000.0, low_open=True)
        for name, high in (
            ("waypoint_period_s", 1.0),
            ("start_tolerance_rad", 0.5),
            ("goal_tolerance_rad", 0.5),
            # Timeouts: a minute is beyond any answer the drivers wait for.
            ("settle_timeout_s", 60.0),
            ("serial_read_timeout_s", 60.0),
            ("serial_write_timeout_s", 60.0),
            ("reply_timeout_s", 60.0),
            ("stale_timeout_s", 60.0),
            ("camera_timeout_s", 60.0),
            ("gripper_motion_timeout_s", 60.0),
        ):
            require_in(getattr(self, name), name, 0, high, low_open=True)
        # The board's stream period goes on the wire in whole milliseconds (a u16,
        # docs/serial_protocol.md); it must fit under the stale timeout's minute.
        require_in(self.taxel_stream_period_s, "taxel_stream_period_s", 1e-3, 60.0)
        require(self.arm_model in ARM_MODELS, "arm_model", f"must be one of {', '.join(ARM_MODELS)}")
        for name, n in (
            ("joint_stiffness_nm_rad", 7),
            ("joint_damping_nms_rad", 7),
            ("payload_com_m", 3),
            ("payload_inertia_kg_m2", 9),
        ):
            values = getattr(self, name)
            require(len(values) == n, name, f"must have {n} values")
            require(all(math.isfinite(v) for v in values), name, "must be finite")
        for name in ("joint_stiffness_nm_rad", "joint_damping_nms_rad"):
            require(all(v >= 0 for v in getattr(self, name)), name, "must be >= 0")
        require(
            0.0 <= self.payload_mass_kg <= 3.0, "payload_mass_kg", "must be in [0, 3] (the arm's payload)"
        )
        require(0.0 < self.franky_dynamics_factor <= 1.0, "franky_dynamics_factor", "must be in (0, 1]")
        require_in(self.command_retries, "command_retries", 0, 100)
        for name in ("joint_stiffness_nm_rad", "joint_damping_nms_rad"):
            require(
                all(v <= 1e4 for v in getattr(self, name)), name, "must be <= 1e4 (the FCI's torque limits)"
            )
        require(
            self.serial_read_timeout_s < self.reply_timeout_s,
            "serial_read_timeout_s",
            "must be < reply_timeout_s (a reply must fit in several reads)",
        )
        require(
            self.taxel_stream_period_s < self.stale_timeout_s,
            "stale_timeout_s",
            "must be > taxel_stream_period_s",
        )

    @property
    def arm(self) -> str:
        """The arm model in use: ``arm_model``, or for "auto" the one the backend drives."""
        return _ARM_OF_BACKEND[self.franka_backend] if self.arm_model == "auto" else self.arm_model

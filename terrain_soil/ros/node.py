"""
The terrain_soil ROS 2 node: deformable-soil resistance served to a vehicle simulator.

The node is an adapter and nothing more. Its subscriptions hand JointState,
Odometry and PoseStamped messages to an :class:`~terrain_soil.bridge.InputTracker`;
a timer on the node's clock (so that ``use_sim_time`` and ``/clock`` drive it)
steps the :class:`~terrain_soil.core.model.TerrainModel` by the elapsed time and
publishes what :mod:`terrain_soil.bridge` builds from the result. Every
parameter is declared from :data:`terrain_soil.core.params.SCHEMA` and validated by
:func:`terrain_soil.core.params.validate`, at start-up and on every set. This is the
only module of the package that imports ``rclpy``.

Run it as ``ros2 run terrain_soil terrain_soil_node --ros-args --params-file
<share>/config/stryker_cl.yaml`` or, from a pip install, ``terrain_soil_node
--ros-args --params-file config/stryker_cl.yaml``; see ``docs/node.md``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Vector3, Wrench, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy_impl
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout, String
from std_srvs.srv import Trigger

from terrain_soil.bridge.loop import output_divider, step_or_zero, wrench_wheels
from terrain_soil.bridge.messages import MessageTypes, layout_yaml, stamp_to_s, vehicle_totals_msg, wheel_snapshot_msg, wheel_wrench_msg
from terrain_soil.bridge.soil_map import SoilMapJob
from terrain_soil.bridge.topics import load_topic_config, msg_config_dir
from terrain_soil.bridge.inputs import InputTracker, Rejection
from terrain_soil.core.model import StepResult, TerrainModel
from terrain_soil.core.params import NODE_NAME, SCHEMA, ParamError, ParamSpec, TerrainParams, validate
from terrain_soil.core.grid import SoilStateError

__all__ = [
    "SOIL_STATE_FILE_DEFAULT",
    "LoopStats",
    "Status",
    "TerrainSoilNode",
    "diagnostic_statuses",
    "main",
    "parameter_descriptor",
]

#: Default of the ``soil_state_file`` parameter of the save/load services ('~' is expanded).
SOIL_STATE_FILE_DEFAULT = "~/.ros/terrain_soil_state.npz"

_STRUCTURAL_TEXT = "structural: read-only, restart to change"
_ROS_TYPES = {
    "double": Parameter.Type.DOUBLE,
    "integer": Parameter.Type.INTEGER,
    "bool": Parameter.Type.BOOL,
    "string": Parameter.Type.STRING,
    "double_array": Parameter.Type.DOUBLE_ARRAY,
    "string_array": Parameter.Type.STRING_ARRAY,
}
_SCHEMA_BY_NAME = {spec.name: spec for spec in SCHEMA}
_SOIL_STATE_FILE = "soil_state_file"
_RCLError = _rclpy_impl.RCLError
# A tick that comes this many periods after the previous one is counted as late.
_LATE_FACTOR = 1.5
# Repeated warnings of one kind are logged at most this often [s].
_LOG_THROTTLE_S = 5.0
# Tiles of the soil map read per tick (0.05-0.15 ms each), see SoilMapJob.
_MAP_TILES_PER_TICK = 4

#: rclpy message classes for the builders of :mod:`terrain_soil.bridge`.
MESSAGE_TYPES = MessageTypes(
    Header=Header, Time=Time, Vector3=Vector3, Wrench=Wrench, WrenchStamped=WrenchStamped,
    Float64MultiArray=Float64MultiArray, MultiArrayLayout=MultiArrayLayout,
    MultiArrayDimension=MultiArrayDimension, PointCloud2=PointCloud2, PointField=PointField,
    uint8_sequence=np.ndarray.tobytes,
)


# --- parameters ------------------------------------------------------------------------
def parameter_descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """
    The ROS parameter descriptor of one schema parameter.

    Parameters
    ----------
    spec : ParamSpec
        Schema entry.

    Returns
    -------
    rcl_interfaces.msg.ParameterDescriptor
        Type, description (with the unit), ``FloatingPointRange`` or
        ``IntegerRange`` from the schema bounds (for arrays they bound every
        element, which ``additional_constraints`` says since rclpy checks only
        scalars), and ``read_only`` for structural parameters.
    """
    descriptor = ParameterDescriptor(
        name=spec.name, type=_ROS_TYPES[spec.type].value, description=spec.description,
        read_only=spec.structural,
    )
    constraints = []
    if spec.min_value is not None or spec.max_value is not None:
        low = -sys.float_info.max if spec.min_value is None else spec.min_value
        high = sys.float_info.max if spec.max_value is None else spec.max_value
        if spec.type == "integer":
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        else:
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)
            ]
        if spec.type.endswith("_array"):
            constraints.append(f"every element in [{low:g}, {high:g}]")
    if spec.structural:
        constraints.append(_STRUCTURAL_TEXT)
    descriptor.additional_constraints = "; ".join(constraints)
    return descriptor


def _soil_state_descriptor() -> ParameterDescriptor:
    return ParameterDescriptor(
        name=_SOIL_STATE_FILE, type=Parameter.Type.STRING.value,
        description="Soil state file written by ~/save_soil and read by ~/load_soil; "
                    "'~' is expanded [path]",
        additional_constraints="not empty",
    )


def _python_value(spec: ParamSpec, value: Any) -> Any:
    """A parameter value in the Python type the schema validates (lists for arrays)."""
    return list(value) if spec.type.endswith("_array") else value


def _declare_error(spec: ParamSpec, value: Any, err: Exception) -> ParamError:
    """A one-line, actionable ParamError for a value rclpy refused at declaration."""
    if isinstance(err, InvalidParameterTypeException):
        hint = ""
        if spec.type in ("double", "double_array"):
            hint = "; write numbers with a decimal point (1.0, not 1)"
        return ParamError(f"{spec.name}: {value!r} has the wrong type, expected {spec.type}{hint}")
    try:
        validate({spec.name: _python_value(spec, value)})
    except ParamError as schema_err:
        return schema_err
    return ParamError(f"{spec.name}: {err}")


def _ros_builtin(name: str) -> bool:
    """Parameters that rclpy owns, not terrain_soil."""
    return name in ("use_sim_time", "start_type_description_service") or name.startswith(
        "qos_overrides."
    )


def _qos(profile: Mapping[str, Any]) -> QoSProfile:
    """A QoS profile from one ``qos:`` entry of ``msg_config/topics.yaml``."""
    return QoSProfile(
        reliability=ReliabilityPolicy[str(profile["reliability"]).upper()],
        history=HistoryPolicy[str(profile["history"]).upper()],
        depth=int(profile["depth"]),
        durability=DurabilityPolicy[str(profile["durability"]).upper()],
    )


# --- loop statistics ------------------------------------------------------------------
@dataclass
class LoopStats:
    """
    Timing and error counts of the update loop, in total and per diagnostics window.

    Attributes
    ----------
    period_s : float
        Target tick period [s].
    ticks, overruns, late_ticks, model_errors, stale_ticks, clock_resets : int
        Totals since start: ticks; ticks whose work took longer than the period;
        ticks more than 1.5 periods after the previous one; ModelErrors caught;
        ticks with stale or missing inputs; jumps back of the node clock.
    """

    period_s: float
    ticks: int = 0
    overruns: int = 0
    late_ticks: int = 0
    model_errors: int = 0
    stale_ticks: int = 0
    clock_resets: int = 0
    last_model_error: str = ""
    last_tick_s: float | None = None
    _window: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._window = self._empty_window(None)

    @staticmethod
    def _empty_window(start_s: float | None) -> dict[str, float]:
        return {"start_s": math.nan if start_s is None else start_s, "ticks": 0, "steps": 0,
                "step_sum_s": 0.0, "step_max_s": 0.0, "work_sum_s": 0.0, "work_max_s": 0.0,
                "overruns": 0, "model_errors": 0, "stale_ticks": 0}

    def elapsed(self, now_s: float) -> float:
        """
        Time since the previous tick on the node clock [s].

        The first tick counts one period; a negative value means the clock jumped back.
        """
        previous, self.last_tick_s = self.last_tick_s, now_s
        if math.isnan(self._window["start_s"]):
            self._window["start_s"] = now_s
        if previous is None:
            return self.period_s
        dt_s = now_s - previous
        if dt_s > _LATE_FACTOR * self.period_s:
            self.late_ticks += 1
        return dt_s

    def restart(self, now_s: float) -> None:
        """Start over after a jump back of the clock (the window too)."""
        self.clock_resets += 1
        self.last_tick_s = now_s
        self._window = self._empty_window(now_s)

    def record(self, work_s: float, step_s: float | None, *, stale: bool,
               model_error: str | None = None) -> None:
        """Account for one tick: wall time of its work and of the model step [s]."""
        w = self._window
        self.ticks += 1
        w["ticks"] += 1
        w["work_sum_s"] += work_s
        w["work_max_s"] = max(w["work_max_s"], work_s)
        if work_s > self.period_s:
            self.overruns += 1
            w["overruns"] += 1
        if step_s is not None:
            w["steps"] += 1
            w["step_sum_s"] += step_s
            w["step_max_s"] = max(w["step_max_s"], step_s)
        if stale:
            self.stale_ticks += 1
            w["stale_ticks"] += 1
        if model_error is not None:
            self.model_errors += 1
            w["model_errors"] += 1
            self.last_model_error = model_error

    def take_window(self, now_s: float) -> dict[str, float]:
        """
        The statistics of the window that ends at ``now_s``, and start a new one.

        Returns
        -------
        dict
            ``achieved_rate_hz`` (ticks per second of node clock), ``step_mean_s``,
            ``step_max_s``, ``work_mean_s``, ``work_max_s``, ``overruns``,
            ``model_errors``, ``stale_ticks``, ``ticks``.
        """
        w, self._window = self._window, self._empty_window(now_s)
        span_s = now_s - w["start_s"]
        ticks = w["ticks"]
        return {
            "ticks": ticks,
            "achieved_rate_hz": ticks / span_s if span_s > 0.0 else 0.0,
            "step_mean_s": w["step_sum_s"] / w["steps"] if w["steps"] else 0.0,
            "step_max_s": w["step_max_s"],
            "work_mean_s": w["work_sum_s"] / ticks if ticks else 0.0,
            "work_max_s": w["work_max_s"],
            "overruns": w["overruns"],
            "model_errors": w["model_errors"],
            "stale_ticks": w["stale_ticks"],
        }


# --- diagnostics ----------------------------------------------------------------------
@dataclass(frozen=True)
class Status:
    """One diagnostics entry: level (0 OK, 1 WARN, 2 ERROR), name, message, key-values."""

    level: int
    name: str
    message: str
    values: dict[str, str]


def diagnostic_statuses(
    window: Mapping[str, float],
    loop: LoopStats,
    tracker: InputTracker,
    model: TerrainModel,
    *,
    target_rate_hz: float,
    input_age_s: float,
    stale_timeout_s: float,
    new_rejections: Mapping[str, int],
    pose_topic: str,
) -> list[Status]:
    """
    The node's diagnostics: loop timing, inputs, soil grid.

    Parameters
    ----------
    window : Mapping
        :meth:`LoopStats.take_window` of the last diagnostics period.
    loop : LoopStats
        Totals since start.
    tracker : InputTracker
        Rejection counts, ignored joints, missing wheels.
    model : TerrainModel
        Soil grid size and model time.
    target_rate_hz : float
        ``update_rate_hz`` [Hz].
    input_age_s : float
        Age of the oldest needed input at the diagnostics time [s].
    stale_timeout_s : float
        ``stale_input_timeout_s`` [s].
    new_rejections : Mapping
        Rejections per kind since the previous diagnostics.
    pose_topic : str
        Configured separate pose topic, '' for none.

    Returns
    -------
    list of Status
    """
    ms = 1e3
    loop_values = {
        "achieved_rate_hz": f"{window['achieved_rate_hz']:.1f}",
        "target_rate_hz": f"{target_rate_hz:.1f}",
        "step_time_mean_ms": f"{window['step_mean_s'] * ms:.3f}",
        "step_time_max_ms": f"{window['step_max_s'] * ms:.3f}",
        "tick_work_mean_ms": f"{window['work_mean_s'] * ms:.3f}",
        "tick_work_max_ms": f"{window['work_max_s'] * ms:.3f}",
        "overruns": str(int(window["overruns"])),
        "overruns_total": str(loop.overruns),
        "late_ticks_total": str(loop.late_ticks),
        "model_errors_total": str(loop.model_errors),
        "last_model_error": loop.last_model_error,
        "node_clock_resets_total": str(loop.clock_resets),
        "ticks_total": str(loop.ticks),
    }
    if window["model_errors"]:
        loop_status = Status(2, f"{NODE_NAME}: loop", f"{int(window['model_errors'])} model "
                             f"errors, zero forces sent: {loop.last_model_error}", loop_values)
    elif window["overruns"] or window["achieved_rate_hz"] < 0.9 * target_rate_hz:
        loop_status = Status(1, f"{NODE_NAME}: loop",
                             f"{window['achieved_rate_hz']:.1f} Hz of {target_rate_hz:.1f} Hz, "
                             f"{int(window['overruns'])} overruns", loop_values)
    else:
        loop_status = Status(0, f"{NODE_NAME}: loop", f"{window['achieved_rate_hz']:.1f} Hz",
                             loop_values)

    pose_source = ("integrated odometry twist" if tracker.integrating_twist
                   else (pose_topic or "odometry pose"))
    input_values = {
        "input_age_s": f"{input_age_s:.3f}" if math.isfinite(input_age_s) else "inf",
        "stale_input_timeout_s": f"{stale_timeout_s:.3f}",
        "stale_ticks": str(int(window["stale_ticks"])),
        "stale_ticks_total": str(loop.stale_ticks),
        "pose_source": pose_source,
        "ignored_joints": ",".join(sorted(tracker.ignored_joints)),
        "missing_wheels": ",".join(tracker.missing_wheels()),
        "last_rejection": tracker.last_rejection.detail if tracker.last_rejection else "",
    }
    counts = dict(tracker.counts)
    input_values["input_clock_resets_total"] = str(counts.pop("clock_reset", 0))
    input_values.update({f"rejected.{kind}": str(n) for kind, n in sorted(counts.items())})
    new_resets = new_rejections.get("clock_reset", 0)
    new_rejections = {k: n for k, n in new_rejections.items() if k != "clock_reset"}
    n_new = sum(new_rejections.values())
    if abs(input_age_s) > stale_timeout_s:
        ahead = math.isfinite(input_age_s) and input_age_s < 0.0
        why = (f"inputs stamped {-input_age_s:.2f} s ahead of the node clock (use_sim_time?)"
               if ahead else f"inputs stale (age {input_values['input_age_s']} s > "
               f"{stale_timeout_s:g} s)")
        inputs_status = Status(1, f"{NODE_NAME}: inputs", why + ": zero forces", input_values)
    elif new_resets:
        inputs_status = Status(1, f"{NODE_NAME}: inputs", f"input stamps jumped back {new_resets} "
                               "time(s) (simulator reset): soil reset", input_values)
    elif n_new:
        kinds = ", ".join(f"{k} x{n}" for k, n in sorted(new_rejections.items()))
        inputs_status = Status(1, f"{NODE_NAME}: inputs",
                               f"{n_new} inputs rejected ({kinds}): {input_values['last_rejection']}",
                               input_values)
    elif input_values["missing_wheels"]:
        inputs_status = Status(1, f"{NODE_NAME}: inputs",
                               f"no spin rate yet for {input_values['missing_wheels']}", input_values)
    else:
        inputs_status = Status(0, f"{NODE_NAME}: inputs", "ok", input_values)

    grid = model.grid
    soil_values = {
        "grid_memory_bytes": str(grid.memory_bytes),
        "grid_memory_mib": f"{grid.memory_bytes / 2**20:.1f}",
        "tiles": str(grid.n_tiles),
        "resolution_m": f"{grid.resolution_m:g}",
        "model_time_s": f"{model.time_s:.3f}",
    }
    soil_status = Status(0, f"{NODE_NAME}: soil", f"{soil_values['grid_memory_mib']} MiB in "
                         f"{grid.n_tiles} tiles", soil_values)
    return [loop_status, inputs_status, soil_status]


# --- the node --------------------------------------------------------------------------
class TerrainSoilNode(Node):
    """
    The ``terrain_soil`` node.

    Parameters
    ----------
    topic_config : Mapping, optional
        Topics, QoS and frames in the form of ``msg_config/topics.yaml`` (read
        from there when omitted), e.g. to enable the PoseStamped input.
    **kwargs
        Passed to :class:`rclpy.node.Node` (``parameter_overrides``, ``context``, ...).

    Raises
    ------
    ParamError
        When a parameter from ``--params-file`` or the overrides is unknown, of the
        wrong type, out of range or inconsistent; the message names it and the fix.
    """

    def __init__(self, *, topic_config: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._values = self._declare_parameters()
        self._pending: dict[str, Any] = {}
        self._model = TerrainModel(TerrainParams.from_mapping(self._values))
        self._tracker = InputTracker(self._model.params,
                                     max_speed_m_s=self._values["max_plausible_speed_m_s"])
        self._loop = LoopStats(1.0 / self._values["update_rate_hz"])
        self._seen_counts: dict[str, int] = {}
        self._log_next_s: dict[str, float] = {}
        self._configure_dividers()
        self._config = topic_config or load_topic_config()
        wheel_frame = self._config["frames"]["wheel"]
        self._world_frame = self._config["frames"]["world"]
        self._map_job: SoilMapJob | None = None
        self._pose_topic = self._config["inputs"]["pose"]["topic"] or ""

        names = self._model.wheel_names
        self._wheel_frames = [wheel_frame.format(wheel=w) for w in names]
        self._wrench_pubs = [self._output(WrenchStamped, "wheel_wrench", wheel=w) for w in names]
        self._snapshot_pub = self._output(Float64MultiArray, "wheel_snapshot")
        self._totals_pub = self._output(Float64MultiArray, "vehicle_totals")
        self._layout_pub = self._output(String, "layout")
        self._diagnostics_pub = self._output(DiagnosticArray, "diagnostics")
        self._map_pub = self._output(PointCloud2, "soil_map")

        self._input(JointState, "joint_states", self._on_joint_state)
        self._input(Odometry, "odometry", self._on_odometry)
        if self._pose_topic:
            self._input(PoseStamped, "pose", self._on_pose)

        self.create_service(Trigger, "~/reset_soil", self._on_reset_soil)
        self.create_service(Trigger, "~/save_soil", self._on_save_soil)
        self.create_service(Trigger, "~/load_soil", self._on_load_soil)

        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._timer = self.create_timer(self._loop.period_s, self._on_tick)
        self.create_timer(1.0, self._on_diagnostics)

        # Latched (transient local): sent once, late subscribers still get it.
        self._layout_pub.publish(String(data=layout_yaml(names, self._config["outputs"])))
        self.get_logger().info(
            f"{len(names)} wheels at {self._values['update_rate_hz']:g} Hz, grid "
            f"{self._values['grid.resolution_m']:g} m, topics from {msg_config_dir()}"
        )

    # --- set-up helpers ------------------------------------------------------------------
    def _declare_parameters(self) -> dict[str, Any]:
        """Declare the schema parameters (plus ``soil_state_file``) and validate their values."""
        # rclpy keeps the --params-file and parameter_overrides values here; read to name bad ones.
        overrides = {n: p.value for n, p in getattr(self, "_parameter_overrides", {}).items()}
        for spec in SCHEMA:
            try:
                self.declare_parameter(spec.name, spec.default, parameter_descriptor(spec))
            except (InvalidParameterTypeException, InvalidParameterValueException) as err:
                raise _declare_error(spec, overrides.get(spec.name), err) from err
        if _SOIL_STATE_FILE not in _SCHEMA_BY_NAME:
            self.declare_parameter(_SOIL_STATE_FILE, SOIL_STATE_FILE_DEFAULT, _soil_state_descriptor())
        unknown = sorted(n for n in overrides
                         if not self.has_parameter(n) and not _ros_builtin(n))
        if unknown:
            raise ParamError(f"unknown parameter {unknown[0]!r} for node {NODE_NAME} (known ones: "
                             "`python -m terrain_soil.core.params --markdown`)")
        values = {spec.name: _python_value(spec, self.get_parameter(spec.name).value)
                  for spec in SCHEMA}
        return validate(values)

    def _output(self, msg_type: Any, key: str, **names: str) -> Any:
        """A publisher of one ``outputs`` entry of the topic config ({wheel} filled in)."""
        spec = self._config["outputs"][key]
        return self.create_publisher(msg_type, spec["topic"].format(**names),
                                     _qos(self._config["qos"][spec["qos"]]))

    def _input(self, msg_type: Any, key: str, callback: Any) -> Any:
        """A subscription of one ``inputs`` entry; its QoS may be overridden by parameters."""
        spec = self._config["inputs"][key]
        return self.create_subscription(
            msg_type, spec["topic"], callback, _qos(self._config["qos"][spec["qos"]]),
            qos_overriding_options=QoSOverridingOptions.with_default_policies())

    def _configure_dividers(self) -> None:
        rate = self._values["update_rate_hz"]
        self._wrench_every = output_divider(rate, self._values["wrench_rate_hz"])
        self._map_every = output_divider(rate, self._values["map_rate_hz"])

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- properties for tests and tools --------------------------------------------------------
    @property
    def model(self) -> TerrainModel:
        """The terrain model the node steps."""
        return self._model

    @property
    def tracker(self) -> InputTracker:
        """The input tracker fed by the subscriptions."""
        return self._tracker

    @property
    def loop_stats(self) -> LoopStats:
        """Timing and error counts of the update loop."""
        return self._loop

    @property
    def timer_period_s(self) -> float:
        """Period of the current update timer [s]."""
        return self._timer.timer_period_ns * 1e-9

    def soil_state_path(self) -> Path:
        """The ``soil_state_file`` parameter, '~' expanded."""
        return Path(self.get_parameter(_SOIL_STATE_FILE).value).expanduser()

    # --- parameters ---------------------------------------------------------------------
    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Accept a candidate set only if the schema validates it against the current values."""
        changes = {p.name: _python_value(_SCHEMA_BY_NAME[p.name], p.value)
                   for p in parameters if p.name in _SCHEMA_BY_NAME}
        for p in parameters:
            if p.name == _SOIL_STATE_FILE and not (isinstance(p.value, str) and p.value.strip()):
                return SetParametersResult(successful=False,
                                           reason=f"{_SOIL_STATE_FILE} must be a non-empty path")
        try:
            validate(changes, base=self._values)
        except ParamError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        """Keep accepted values for the next tick; a new update rate gets a new timer now."""
        changes = {p.name: _python_value(_SCHEMA_BY_NAME[p.name], p.value)
                   for p in parameters if p.name in _SCHEMA_BY_NAME}
        if not changes:
            return
        self._values = validate(changes, base=self._values)
        self._pending.update(changes)
        if "update_rate_hz" in changes:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / self._values["update_rate_hz"], self._on_tick)

    def _apply_pending(self) -> None:
        changes, self._pending = self._pending, {}
        try:
            self._model.update_parameters(changes)
        except ParamError as err:
            self.get_logger().error(f"parameter change not applied: {err}")
            return
        self._tracker.max_speed_m_s = self._values["max_plausible_speed_m_s"]
        self._loop.period_s = 1.0 / self._values["update_rate_hz"]
        self._configure_dividers()

    # --- inputs ------------------------------------------------------------------------
    def _on_joint_state(self, msg: JointState) -> None:
        self._take("joint_states", self._tracker.add_joint_state(
            msg, stamp_to_s(msg.header.stamp)))

    def _on_odometry(self, msg: Odometry) -> None:
        self._take("odometry", self._tracker.add_odometry(msg, stamp_to_s(msg.header.stamp)))

    def _on_pose(self, msg: PoseStamped) -> None:
        self._take("pose", self._tracker.add_pose(msg, stamp_to_s(msg.header.stamp)))

    def _take(self, topic: str, status: str | Rejection) -> None:
        if status == "reset":
            self._model.reset()
            self.get_logger().warn(f"{topic}: input clock jumped back (simulator reset); soil reset")
        elif isinstance(status, Rejection):
            self._warn_throttled(status.kind, f"input rejected: {status.detail}")

    def _warn_throttled(self, key: str, message: str) -> None:
        # rclpy's own throttling inspects the caller's frame on every call (~0.5 ms).
        now_s = time.monotonic()
        if now_s >= self._log_next_s.get(key, 0.0):
            self._log_next_s[key] = now_s + _LOG_THROTTLE_S
            self.get_logger().warn(message)

    # --- the loop -------------------------------------------------------------------------
    def _on_tick(self) -> None:
        """Step the model by the elapsed node-clock time with the newest inputs and publish."""
        started_s = time.perf_counter()
        now_s = self._now_s()
        dt_s = self._loop.elapsed(now_s)
        if dt_s < 0.0:
            self._loop.restart(now_s)
            self._model.reset()
            self._tracker.clear()
            self.get_logger().warn("node clock jumped back (simulator reset); soil and inputs reset")
            return
        if dt_s == 0.0:
            return
        if self._pending:
            self._apply_pending()
        step_started_s = time.perf_counter()
        result, stale, error = step_or_zero(
            self._model, self._tracker, now_s, dt_s, self._values["stale_input_timeout_s"])
        step_s = None if stale else time.perf_counter() - step_started_s
        if error is not None:
            self._warn_throttled("model_error", f"model step failed: {error}")
        self._publish(result, now_s)
        self._loop.record(time.perf_counter() - started_s, step_s, stale=stale,
                          model_error=error)

    def _publish(self, result: StepResult, now_s: float) -> None:
        table = result.wheel_table()
        self._snapshot_pub.publish(wheel_snapshot_msg(
            MESSAGE_TYPES, result.time_s, result.wheel_names, table))
        self._totals_pub.publish(vehicle_totals_msg(
            MESSAGE_TYPES, result.time_s, result.vehicle_row()))
        tick = self._loop.ticks
        for i in wrench_wheels(tick, len(self._wrench_pubs), self._wrench_every):
            self._wrench_pubs[i].publish(wheel_wrench_msg(
                MESSAGE_TYPES, table, i, now_s, self._wheel_frames[i]))
        if tick % self._map_every == 0 and self._map_job is None:
            pose = self._tracker.vehicle_pose()
            if pose is not None:
                self._map_job = SoilMapJob(
                    self._model, (pose[0], pose[1]), self._values["map_radius_m"], now_s,
                    self._world_frame)
        if self._map_job is not None:
            # A few tiles per tick, so that the map does not stall a fast loop.
            cloud = self._map_job.advance(MESSAGE_TYPES, _MAP_TILES_PER_TICK)
            if self._map_job.done:
                self._map_job = None
            if cloud is not None:
                self._map_pub.publish(cloud)

    def _on_diagnostics(self) -> None:
        now_s = self._now_s()
        counts = dict(self._tracker.counts)
        new = {k: n - self._seen_counts.get(k, 0) for k, n in counts.items()
               if n > self._seen_counts.get(k, 0)}
        self._seen_counts = counts
        statuses = diagnostic_statuses(
            self._loop.take_window(now_s), self._loop, self._tracker, self._model,
            target_rate_hz=self._values["update_rate_hz"],
            input_age_s=self._tracker.input_age_s(now_s),
            stale_timeout_s=self._values["stale_input_timeout_s"],
            new_rejections=new, pose_topic=self._pose_topic,
        )
        self._diagnostics_pub.publish(DiagnosticArray(
            header=Header(stamp=self.get_clock().now().to_msg()),
            status=[DiagnosticStatus(level=bytes([s.level]), name=s.name, message=s.message,
                                     hardware_id=NODE_NAME,
                                     values=[KeyValue(key=k, value=v) for k, v in s.values.items()])
                    for s in statuses],
        ))

    # --- services --------------------------------------------------------------------------
    def _on_reset_soil(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._model.reset()
        response.success = True
        response.message = "soil reset to undisturbed, energies to zero"
        return response

    def _on_save_soil(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        path = self.soil_state_path()
        try:
            self._model.save_state(path)
        except (OSError, ValueError) as err:
            response.success = False
            response.message = f"could not save the soil state to {path}: {err}"
            return response
        response.success = True
        response.message = f"soil state saved to {path}"
        return response

    def _on_load_soil(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        path = self.soil_state_path()
        try:
            self._model.load_state(path)
        except (SoilStateError, OSError, ValueError) as err:
            response.success = False
            response.message = f"soil state unchanged: {err}"
            return response
        response.success = True
        response.message = f"soil state loaded from {path}"
        return response


def main(args: list[str] | None = None) -> int:
    """
    Run the node until shutdown (``terrain_soil_node`` and ``ros2 run terrain_soil terrain_soil_node``).

    Returns
    -------
    int
        0 after a normal shutdown, 2 when the parameters are invalid (one log line says why).
    """
    try:
        rclpy.init(args=args)
    except _RCLError as err:
        # rcl says where in its C sources it failed; the user needs the first clause only.
        reason = str(err).split(", at /")[0]
        rclpy.logging.get_logger(NODE_NAME).fatal(f"invalid arguments: {reason}")
        return 2
    try:
        node = TerrainSoilNode()
    except ParamError as err:
        rclpy.logging.get_logger(NODE_NAME).fatal(f"invalid parameters: {err}")
        rclpy.try_shutdown()
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        rclpy.try_shutdown()
        return 0
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

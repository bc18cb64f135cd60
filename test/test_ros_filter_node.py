"""inssim_filter_node across processes: fed by the simulator over DDS, paced by its progress, it publishes an
estimate for every IMU epoch, equal to the offline filter's, and ends by itself when the simulator's run has ended;
the recording API evaluates it against the truth."""

from __future__ import annotations

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from ros_support import ros_environment

from inssim_ros.analysis.evaluation import metrics
from inssim_ros.analysis.filter_run import run_closed_loop
from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.scenario import load_scenario
from inssim_ros.ros.api import ReferenceFilterProcess, SimulatorProcess

SCENARIO = """\
name: live-filter
seed: 9
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 45.0}
imu: {rate_hz: 50, grade: stim300}
gnss: {grade: mid, rate_hz: 2, lever_arm_m: [0.8, 0.2, -1.2], outages: [{start_s: 30, end_s: 40}]}
motion:
  - [1, 10, 0, 0]
  - [3, 10, 10, 0]
  - [7, 20, 0, -90]
  - [1, 20, 0, 0]
"""
EPOCHS = 3000  # 60 s at 50 Hz


def run_live(scenario, **filter_parameters):
    """The simulator as fast as the filter node takes the data, the filter node (with ``filter_parameters``), and a
    recording of its output."""
    env = ros_environment()
    with SimulatorProcess(env=env, scenario=str(scenario), realtime_factor=0.0, wait_for_subscribers=1,
                          ack_window=200, pace_topic="filter/progress", record={"filter/odom": Odometry}) as simulator:
        with ReferenceFilterProcess(env=env, scenario=str(scenario), progress_topic="filter/progress",
                                    wait_for_subscribers=1, **filter_parameters) as node:  # the recorder's first
            assert simulator.wait(timeout_s=300) == 0, simulator.stderr
            # The simulator's run over, the filter node ends by itself: no signal, exit 0, its summary last.
            assert node.wait(timeout_s=60) == 0, node.stderr
        assert "inssim_filter_node: done: " in node.output[-1]
    return simulator, node


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    """:func:`run_live` of the scenario above, and the offline loop of the same run."""
    scenario = tmp_path_factory.mktemp("filter_node") / "scenario.yaml"
    scenario.write_text(SCENARIO)
    simulator, node = run_live(scenario)
    return simulator, node, run_closed_loop(SampleStream(load_scenario(scenario)))


def test_every_epoch_is_estimated_and_every_fix_used(live_run):
    """3000 estimates for 3000 IMU messages; every fix outside the outage used, none late."""
    simulator, node, offline = live_run
    assert len(simulator._recording.recorder.messages["filter/odom"]) == EPOCHS
    summary = node.output[-1]
    fixes = len(offline.truth.fix_time_s)
    assert f"{EPOCHS} IMU messages, {EPOCHS} estimates published, {fixes} fixes used, 0 late fixes" in summary


def test_the_live_estimate_equals_the_offline_filters(live_run):
    """The same data give the same estimate: positions within 1e-6 m (the fixes' degrees and the ENU messages
    round), velocity within 1e-8 m/s, attitude within 1e-8 deg, sigmas to 1e-9 relative."""
    simulator, _, offline = live_run
    live = simulator.evaluation("filter/odom")
    reference = offline.evaluation
    expected_rows = slice(1, None)  # the offline loop starts with t = 0; the node's first estimate is epoch 1
    np.testing.assert_allclose(live.time_s, reference.time_s[expected_rows], rtol=0, atol=1e-9)
    np.testing.assert_allclose(live.position_error_n_m, reference.position_error_n_m[expected_rows], rtol=0,
                               atol=1e-6)
    np.testing.assert_allclose(live.velocity_error_n_mps, reference.velocity_error_n_mps[expected_rows], rtol=0,
                               atol=1e-8)
    np.testing.assert_allclose(np.degrees(live.euler_error_rad), np.degrees(reference.euler_error_rad[expected_rows]),
                               rtol=0, atol=1e-8)
    np.testing.assert_allclose(live.estimate.position_std_n_m, reference.estimate.position_std_n_m[expected_rows],
                               rtol=1e-9)
    np.testing.assert_allclose(live.estimate.euler_std_rad, reference.estimate.euler_std_rad[expected_rows],
                               rtol=1e-6)
    figures = metrics(live)
    assert figures["in_outages"]["epochs"] > 0
    assert 0.3 < figures["normalized_error_rms"]["position_n"] < 3.0


def test_in_process_the_simulator_node_records_and_evaluates(tmp_path):
    """create_simulator_node(record=...) beside the filter node in one executor: after the run its recorder
    evaluates filter/odom against the truth, every epoch, the same as the offline filter."""
    import time

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from inssim_ros.ros.api import create_simulator_node
    from inssim_ros.ros.filter_node import FilterNode

    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO.replace("[1, 20, 0, 0]", "[1, 1, 0, 0]").replace("[7, 20, 0, -90]", "[7, 9, 0, -90]"))
    env = ros_environment()
    context = Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        filter_node = FilterNode(context=context, parameter_overrides=[
            Parameter("scenario", value=str(scenario)), Parameter("progress_topic", value="filter/progress")])
        simulator = create_simulator_node(context=context, record={"filter/odom": Odometry}, scenario=str(scenario),
                                          realtime_factor=0.0, wait_for_subscribers=1, pace_topic="filter/progress",
                                          ack_window=100)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(filter_node)
        executor.add_node(simulator)
        simulator.start()
        deadline = time.monotonic() + 300.0  # a bound against a hang, not a speed requirement
        while ((not simulator.finished.is_set() or filter_node.counts["imu"] < simulator.stream.truth.last_epoch)
               and time.monotonic() < deadline):
            executor.spin_once(timeout_sec=0.05)  # until the filter has taken the last sample
        filter_node.flush()
        recorded = simulator.recorder.messages
        while ((len(recorded["filter/odom"]) < filter_node.counts["published"]
                or len(recorded["ground_truth/odom"]) < simulator.stream.truth.last_epoch)
               and time.monotonic() < deadline):
            executor.spin_once(timeout_sec=0.05)  # until the recording holds every estimate and the whole truth
        live = simulator.recorder.evaluation("filter/odom")
    finally:
        rclpy.try_shutdown(context=context)
    offline = run_closed_loop(SampleStream(load_scenario(scenario))).evaluation
    assert len(live.time_s) == len(offline.time_s) - 1 == simulator.stream.truth.last_epoch
    np.testing.assert_allclose(live.position_error_n_m, offline.position_error_n_m[1:], rtol=0, atol=1e-6)


AIDED_SCENARIO = SCENARIO.replace("name: live-filter", "name: live-aided-filter").replace(
    "outages: [{start_s: 30, end_s: 40}]}",
    "outages: [{start_s: 30, end_s: 40}], heading: {baseline_m: [1.0, 0.3, 0.0], std_deg: 0.2}}\n"
    "odometer: {grade: wheel_speed, rate_hz: 25, lever_arm_m: [-1.2, 0.8, 0.4]}")


def test_the_live_aided_estimate_equals_the_offline_filters(tmp_path):
    """use_odometer, nhc_std_mps 0.1 and use_heading: the node waits for odom/wheel and gnss/heading as for the
    fixes, and its estimate is the offline loop's with the same aiding (positions within 1e-6 m, velocity 1e-8
    m/s, attitude 1e-8 deg)."""
    from inssim_ros.analysis.filter_run import AidingChoice

    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(AIDED_SCENARIO)
    simulator, node = run_live(scenario, use_odometer=True, nhc_std_mps=0.1, use_heading=True)
    aiding = AidingChoice(odometer=True, nhc=True, heading=True, nhc_std_mps=0.1)
    offline = run_closed_loop(SampleStream(load_scenario(scenario)), aiding=aiding).evaluation
    plain = run_closed_loop(SampleStream(load_scenario(scenario))).evaluation
    assert f"{EPOCHS} IMU messages, {EPOCHS} estimates published" in node.output[-1]
    # Compared where the recording has the truth too (it records from the moment it matched the simulator's topics).
    live = simulator.evaluation("filter/odom")
    rows = np.searchsorted(offline.time_s, live.time_s - 1e-9)
    assert len(rows) > EPOCHS // 2 and np.allclose(offline.time_s[rows], live.time_s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(live.position_error_n_m, offline.position_error_n_m[rows], rtol=0, atol=1e-6)
    np.testing.assert_allclose(live.velocity_error_n_mps, offline.velocity_error_n_mps[rows], rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.degrees(live.euler_error_rad), np.degrees(offline.euler_error_rad[rows]), rtol=0,
                               atol=1e-8)
    assert np.max(np.abs(offline.velocity_error_n_mps - plain.velocity_error_n_mps)) > 1e-3  # the aiding acted


def test_the_filter_node_refuses_bad_parameters_in_process_with_the_command_lines_words():
    """FilterNode(parameter_overrides=...) refuses what its command line would, with the same line (ParameterError
    naming the parameter): a NaN or negative constraint, an invalid progress topic, a frame id with a slash, a
    mistyped switch, an unknown parameter."""
    import math

    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from inssim_ros.ros.filter_node import FilterNode
    from inssim_ros.ros.node_parameters import ParameterError
    from inssim_ros.ros.parameters import FILTER, CommandLineError, check_command

    env = ros_environment()
    context = Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        for name, value, text in (("nhc_std_mps", math.nan, "nan"), ("nhc_std_mps", -0.5, None),
                                  ("progress_topic", "bad topic", None), ("map_frame", "/map", None),
                                  ("use_odometer", 1, None), ("sed", 1, None)):
            with pytest.raises(CommandLineError) as command_line:
                check_command(["inssim_filter_node", "--ros-args", "-p", f"{name}:={text or value}"], FILTER)
            with pytest.raises(ParameterError) as in_process:
                FilterNode(parameter_overrides=[Parameter(name, value=value)], context=context)
            assert str(in_process.value) == str(command_line.value) and in_process.value.parameter == name
    finally:
        rclpy.shutdown(context=context)


def test_a_shared_parameter_file_starts_the_filter_node_with_other_nodes_keys_said(tmp_path):
    """A parameter file shared with other nodes (their keys under /**, the filter's own under its name) starts
    inssim_filter_node: one info line names the keys it ignores and the file, then its ready line; SIGINT: 130."""
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO)
    shared = tmp_path / "shared.yaml"
    shared.write_text(f"/**:\n  ros__parameters:\n    frequency: 30.0\n    use_sim_time: false\ninssim_filter_node:\n"
                      f"  ros__parameters:\n    scenario: {scenario}\n    nhc_std_mps: 0.1\n")
    node = ReferenceFilterProcess(env=ros_environment())
    node.command += ["--ros-args", "--params-file", str(shared)]
    with node:
        pass  # ready: it said where it publishes
    assert node.process.returncode == 130, node.stderr
    assert node.output[0] == (f"inssim_filter_node: ignoring frequency from the /** section of {shared}: not "
                              "parameters of inssim_filter_node")
    assert node.output[1].startswith("inssim_filter_node: filtering live-filter")

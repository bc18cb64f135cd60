"""The programs and the Python API started from environments other than this venv's own (inssim_ros.environment).

- **Another virtualenv with the ROS wheels** (a filter's test harness in its own venv): built here as venv F whose
  site-packages links every entry of ours except tf2_msgs (no wheel) and this package, and whose lib links our
  shared libraries except tf2_msgs'. F's own bootstrap (the linked ros_wheels_bootstrapper.pth) gives F's
  processes ``_ROS_WHEELS_BOOTSTRAP_COMPLETE=1`` and an ``LD_LIBRARY_PATH`` naming F's folders, which its
  children inherit; started from there, our interpreter skips its bootstrap.
- **``env -i PATH=/usr/bin:/bin``** plus the test's ROS domain (cron, systemd, a CI runner): no HOME.

From each, the console scripts and a harness using SimulatorProcess and ReferenceFilterProcess run one tiny
scenario; each run must exit as the programs do and its data must arrive here over DDS, complete.
"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import sysconfig
import time
import venv
from pathlib import Path

import pytest
from nav_msgs.msg import Odometry
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from ros_support import TOPICS, Collector, ros_environment, stamp_ns
from tf2_msgs.msg import TFMessage

from inssim_ros.environment import (
    BOOTSTRAP_VARIABLE,
    LIBRARY_PATH_VARIABLE,
    REEXEC_MARKER,
    library_path,
    ros_home,
    ros_library_dirs,
)

VENV = Path(sys.prefix)
SITE_PACKAGES = Path(sysconfig.get_paths()["purelib"])
SCRIPTS = VENV / "lib" / "inssim_ros"
PYTHON = VENV / "bin" / "python"
BARE_PATH = "/usr/bin:/bin"
LEFT_OUT_OF_F = ("tf2_msgs", "libtf2_msgs")  # the package without a wheel, which make setup builds into .venv
RUN_TIMEOUT_S = 120.0  # bounds against a hang, not speed requirements
ARRIVAL_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 30.0
SCENARIO = """\
name: environments
seed: 3
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 4.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 30.0}
imu: {rate_hz: 50, grade: stim300}
gnss: {grade: mid, rate_hz: 5, lever_arm_m: [0.5, 0.2, -1.0]}
motion:
  - [1, 2, 0, 0]
"""
IMU_SAMPLES = 100  # 2 s at 50 Hz: one sample per interval, the first ending at 20 ms; the filter estimates each
GNSS_LEVER_ARM_FLU_M = (0.5, -0.2, 1.0)  # the scenario's FRD lever arm, y and z negated (SPEC section 1)
# The harness of the other venv: starts its arguments as a child, passes SIGINT on, exits with the child's status.
FOREIGN_HARNESS = """\
import signal, subprocess, sys
child = subprocess.Popen(sys.argv[1:])
signal.signal(signal.SIGINT, lambda signum, frame: child.send_signal(signum))
sys.exit(child.wait())
"""
# A user's script with the Python API: with "filter", the reference filter (once the test's collector subscribes
# its estimates); the simulator (once the collector, and the filter, subscribe its IMU); exit 0 when they did.
API_HARNESS = """\
import contextlib, sys
from inssim_ros.ros.api import ReferenceFilterProcess, SimulatorProcess
scenario, with_filter = sys.argv[1], sys.argv[2:] == ["filter"]
with contextlib.ExitStack() as stack:
    node = None
    if with_filter:
        node = stack.enter_context(ReferenceFilterProcess(scenario=scenario, wait_for_subscribers=1))
    with SimulatorProcess(scenario=scenario, realtime_factor=0.0, wait_for_subscribers=1 + with_filter) as simulator:
        simulator_status = simulator.wait(120)
filter_status = 0 if node is None else node.process.returncode
print(f"simulator {simulator_status}, filter {filter_status}", simulator.stderr, node and node.stderr, sep="\\n",
      file=sys.stderr)
sys.exit(0 if simulator_status == 0 and filter_status in (0, 130) else 1)
"""
# What rclpy cannot do in each environment without the programs' preparation (the failures being fixed).
TF_PUBLISHER = ("import rclpy; from tf2_msgs.msg import TFMessage; rclpy.init(); "
                "rclpy.create_node('probe').create_publisher(TFMessage, '/tf_static', 1)")
RCLPY_INIT = "import rclpy; rclpy.init()"
# A program's first lines, as a probe: count its starts, prepare as PROBE_PROGRAM (the name its argv gives it, or
# another name: an entry point run in-process), report what it runs with.
PROBE = """\
import json, os, sys
with open(sys.argv[1], "a") as starts:
    starts.write("start\\n")
from inssim_ros import environment
environment.prepare(os.environ.get("PROBE_PROGRAM", "probe"))
print(json.dumps({"argv": sys.orig_argv, "library_path": os.environ.get("LD_LIBRARY_PATH", ""),
                  "marker": os.environ.get(environment.REEXEC_MARKER), "ros_home": os.environ.get("ROS_HOME")}))
"""


def _link_all(source: Path, target: Path, pattern: str, leave_out: tuple[str, ...]) -> None:
    for entry in source.glob(pattern):
        if not entry.name.startswith(leave_out):
            (target / entry.name).symlink_to(entry)


@pytest.fixture(scope="module")
def foreign(tmp_path_factory) -> dict:
    """Venv F (module docstring), the scripts, the scenario, and F's environment as its bootstrap leaves it."""
    root = tmp_path_factory.mktemp("environments")
    folder = root / "F"
    venv.EnvBuilder(symlinks=True, with_pip=False).create(folder)  # in-process, links: some 25 ms
    this_package = ("inssim", "__editable__", "easy-install.pth", "__pycache__")  # and its editable install
    _link_all(SITE_PACKAGES, folder / SITE_PACKAGES.relative_to(VENV), "*", (*LEFT_OUT_OF_F, *this_package))
    _link_all(VENV / "lib", folder / "lib", "*.so*", LEFT_OUT_OF_F)
    files = {"harness": FOREIGN_HARNESS, "api_harness": API_HARNESS, "probe": PROBE, "scenario.yaml": SCENARIO}
    for name, text in files.items():
        (root / name).write_text(text)
    # This process's environment without what our bootstrap added: F's bootstrap runs as in a fresh shell.
    clean = {name: value for name, value in os.environ.items()
             if name not in (BOOTSTRAP_VARIABLE, LIBRARY_PATH_VARIABLE)}
    probe = subprocess.run([folder / "bin" / "python", "-c", "import importlib.util, json, os; print(json.dumps("
                            "{'env': dict(os.environ), 'ours': importlib.util.find_spec('inssim_ros') is not None, "
                            "'tf2_msgs': importlib.util.find_spec('tf2_msgs') is not None}))"],
                           env=clean, cwd=root, capture_output=True, text=True, timeout=60, check=True)
    seen = json.loads(probe.stdout)
    f_library_path = seen["env"][LIBRARY_PATH_VARIABLE].split(os.pathsep)
    # F is what it stands for: a venv with the ROS wheels and neither this package nor tf2_msgs, bootstrapped to
    # its own library folder and not ours.
    assert not seen["ours"] and not seen["tf2_msgs"] and seen["env"][BOOTSTRAP_VARIABLE] == "1"
    assert str(folder / "lib") in f_library_path and str(VENV / "lib") not in f_library_path
    return {"root": root, "f_python": folder / "bin" / "python", "f_lib": folder / "lib", "clean": clean,
            "env": seen["env"], "scenario": root / "scenario.yaml"}


def bare_environment(ros: dict[str, str]) -> dict[str, str]:
    """``env -i PATH=/usr/bin:/bin`` and the test's ROS domain."""
    return {"PATH": BARE_PATH, **ros}


def node_arguments(scenario: Path, subscribers: int = 1) -> list[str]:
    """inssim_node on the tiny scenario, as fast as acknowledged, once ``subscribers`` IMU subscriptions exist."""
    return ["--ros-args", "-p", f"scenario:={scenario}", "-p", "realtime_factor:=0.0", "-p",
            f"wait_for_subscribers:={subscribers}"]


def filter_arguments(scenario: Path) -> list[str]:
    """inssim_filter_node on the tiny scenario, once the collector's subscription to its estimates exists."""
    return ["--ros-args", "-p", f"scenario:={scenario}", "-p", "wait_for_subscribers:=1"]


def start(command: list, env: dict[str, str], log: Path) -> subprocess.Popen:
    """``command`` with stdout and stderr in ``log``."""
    with log.open("w") as output:
        return subprocess.Popen([str(part) for part in command], env=env, cwd=log.parent, stdout=output,
                                stderr=subprocess.STDOUT)


def collector_with_tf_static(ros: dict[str, str], topics: dict) -> Collector:
    """A collector of ``topics`` and of /tf_static (tf2's static QoS: transient local, so it is not missed)."""
    collector = Collector(ros, topics=topics)
    collector.received["tf_static"] = []
    qos = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
    collector.node.create_subscription(TFMessage, "/tf_static", collector.received["tf_static"].append, qos)
    return collector


def collect(command: list, env: dict[str, str], ros: dict[str, str], log: Path, *, topics: dict,
            expected: dict[str, int]) -> tuple[int, Collector]:
    """Run ``command`` to its end with a collector of ``topics`` (and /tf_static) on the domain of ``ros``; then
    spin until ``expected`` counts arrived (or the arrival timeout). The exit status and the collector (closed)."""
    collector = collector_with_tf_static(ros, topics)
    try:
        process = start(command, env, log)
        try:
            collector.spin_until(lambda: process.poll() is not None, RUN_TIMEOUT_S)
        finally:
            if process.poll() is None:
                process.kill()
            status = process.wait()
        if status == 0:
            collector.spin_until(lambda: all(len(collector.received[name]) >= count
                                             for name, count in expected.items()), ARRIVAL_TIMEOUT_S)
    finally:
        collector.close()
    return status, collector


def assert_every_epoch(messages: list, name: str) -> None:
    """Exactly IMU_SAMPLES messages, with distinct increasing stamps (none lost, none twice)."""
    stamps = [stamp_ns(message) for _, message in messages]
    assert len(stamps) == IMU_SAMPLES and stamps == sorted(set(stamps)), f"{name}: {len(stamps)} messages"


def assert_tf_static(collector: Collector) -> None:
    """/tf_static (tf2_msgs, the package F lacks) places imu_link and gnss_link, the latter at the lever arm."""
    (message,) = collector.received["tf_static"]
    placed = {transform.child_frame_id: transform.transform.translation for transform in message.transforms}
    assert {"imu_link", "gnss_link"} <= set(placed)
    translation = placed["gnss_link"]
    assert (translation.x, translation.y, translation.z) == pytest.approx(GNSS_LEVER_ARM_FLU_M, abs=1e-12)


def run_simulator_and_filter(programs: Path, env: dict[str, str], ros: dict[str, str], scenario: Path, root: Path,
                             name: str, *, launcher: list | None = None) -> None:
    """inssim_filter_node and inssim_node (the console scripts in ``programs``, started through ``launcher`` if
    given) in ``env``: the node exits 0 having published every IMU sample and /tf_static, and the filter node,
    fed by it, estimates every epoch and ends by itself (0) when the simulator's run is over."""
    launch = [*(launcher or [])]
    collector = collector_with_tf_static(ros, {"imu": TOPICS["imu"], "odom": ("/filter/odom", Odometry)})
    logs = {program: root / f"{name}_{program}.log" for program in ("inssim_filter_node", "inssim_node")}
    try:
        filter_process = start([*launch, programs / "inssim_filter_node", *filter_arguments(scenario)], env,
                               logs["inssim_filter_node"])
        node = start([*launch, programs / "inssim_node", *node_arguments(scenario, subscribers=2)], env,
                     logs["inssim_node"])  # the collector's IMU subscription and the filter node's
        processes = {"inssim_filter_node": filter_process, "inssim_node": node}
        try:
            collector.spin_until(lambda: all(p.poll() is not None for p in processes.values()), RUN_TIMEOUT_S)
        finally:
            for process in processes.values():
                if process.poll() is None:
                    process.kill()
            statuses = {program: process.wait() for program, process in processes.items()}
        collector.spin_until(lambda: len(collector.received["imu"]) >= IMU_SAMPLES
                             and len(collector.received["odom"]) >= IMU_SAMPLES, ARRIVAL_TIMEOUT_S)
    finally:
        collector.close()
    for program, status in statuses.items():
        assert status == 0, f"{program}: {logs[program].read_text()}"
    assert_every_epoch(collector.received["imu"], "imu")
    assert_every_epoch(collector.received["odom"], "filter/odom")
    assert_tf_static(collector)


def run_api_harness(env: dict[str, str], ros: dict[str, str], scenario: Path, log: Path, *,
                    with_filter: bool) -> None:
    """API_HARNESS (this venv's python) in ``env``: its processes start; every IMU sample, /tf_static (and with
    the filter, an estimate for every epoch) arrive here."""
    topics = {"imu": TOPICS["imu"], **({"odom": ("/filter/odom", Odometry)} if with_filter else {})}
    status, collector = collect([PYTHON, log.parent / "api_harness", scenario, *(["filter"] if with_filter else [])],
                                env, ros, log, topics=topics, expected=dict.fromkeys(topics, IMU_SAMPLES))
    assert status == 0, log.read_text()
    for name, (topic, _) in topics.items():
        assert_every_epoch(collector.received[name], topic)
    assert_tf_static(collector)


# ---------------------------------------------------------------------------------------------- the environments


def test_both_environments_break_rclpy_without_the_programs_preparation(foreign):
    """What the programs fix is real here: in F's environment this venv's interpreter cannot load tf2_msgs' type
    support, and under env -i rclpy.init fails for want of a log folder."""
    probe = subprocess.run([PYTHON, "-c", TF_PUBLISHER], env=foreign["env"], cwd=foreign["root"],
                           capture_output=True, text=True, timeout=60)
    assert probe.returncode != 0 and "tf2_msgs" in probe.stderr, probe.stderr
    probe = subprocess.run([PYTHON, "-c", RCLPY_INIT], env=bare_environment(ros_environment()), cwd=foreign["root"],
                           capture_output=True, text=True, timeout=60)
    assert probe.returncode != 0 and "logging directory" in probe.stderr, probe.stderr


def test_the_node_and_the_filter_node_started_from_another_venv_publish_everything(foreign):
    """F's python starts the console scripts (as a filter's harness in its own venv would): both exit 0, every IMU
    sample, /tf_static and every estimate arrive (their argv reached the restarted programs: the tiny scenario's
    sample count, not the default scenario's)."""
    ros = ros_environment()
    run_simulator_and_filter(SCRIPTS, {**foreign["clean"], **ros}, ros, foreign["scenario"], foreign["root"],
                             "from_f", launcher=[foreign["f_python"], foreign["root"] / "harness"])


def test_the_python_api_in_a_process_with_another_venvs_environment(foreign):
    """A harness run by this venv's python but with F's bootstrap variable and LD_LIBRARY_PATH (so our own
    bootstrap is skipped): SimulatorProcess and ReferenceFilterProcess start their programs (``python -m
    inssim_ros.process``), which restart with their arguments (the tiny scenario's counts) and publish everything."""
    ros = ros_environment()
    run_api_harness({**foreign["env"], **ros}, ros, foreign["scenario"], foreign["root"] / "api_from_f.log",
                    with_filter=True)


def test_the_node_and_the_filter_node_without_home(foreign):
    """``env -i PATH=/usr/bin:/bin`` (and the ROS domain): both exit 0, everything arrives."""
    ros = ros_environment()
    run_simulator_and_filter(SCRIPTS, bare_environment(ros), ros, foreign["scenario"], foreign["root"], "bare")


def test_the_python_api_without_home(foreign):
    """``env -i PATH=/usr/bin:/bin``: the harness with SimulatorProcess, everything arrives. (ReferenceFilterProcess
    starts its program the same way, with this environment: the filter without HOME is the test above.)"""
    ros = ros_environment()
    run_api_harness(bare_environment(ros), ros, foreign["scenario"], foreign["root"] / "api_bare.log",
                    with_filter=False)


# ---------------------------------------------------------------------------------------------- the restart


def run_probe(foreign, env: dict[str, str], *arguments: str) -> tuple[dict, int, str, list]:
    """PROBE with these arguments: what it ran with, how often it started, its stderr, and its command line."""
    starts = foreign["root"] / f"starts-{time.monotonic_ns()}"
    command = [str(PYTHON), str(foreign["root"] / "probe"), str(starts), *arguments]
    result = subprocess.run(command, env=env, cwd=foreign["root"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout), starts.read_text().count("start"), result.stderr, command


def test_the_restart_keeps_the_command_line_and_happens_once(foreign):
    """In F's environment a program restarts once: same argv (with spaces and an empty argument), our folders first
    then F's entries in order, the marker not passed on. With the marker already set it does not restart again
    (one warning line). A host calling an entry point in-process (its argv not that program's) is not restarted.
    In this venv's own environment nothing restarts."""
    ours = [str(VENV / "lib"), *sorted(map(str, SITE_PACKAGES.glob("ros_*.libs")))]
    seen, starts, stderr, command = run_probe(foreign, foreign["env"], "--ros-args", "a b", "")
    assert starts == 2 and seen["argv"] == command
    # F's entries are F/lib and its linked ros_*.libs resolved (by its bootstrap): ours.
    assert seen["library_path"].split(os.pathsep) == [*ours, str(foreign["f_lib"])]
    assert seen["marker"] is None and stderr == ""
    _, starts, stderr, _ = run_probe(foreign, {**foreign["env"], REEXEC_MARKER: "1"})
    assert starts == 1 and stderr.startswith("probe: warning: LD_LIBRARY_PATH") and len(stderr.splitlines()) == 1
    seen, starts, _, _ = run_probe(foreign, {**foreign["env"], "PROBE_PROGRAM": "inssim_node"})
    assert starts == 1 and seen["library_path"] == foreign["env"][LIBRARY_PATH_VARIABLE]
    _, starts, _, _ = run_probe(foreign, dict(os.environ))
    assert starts == 1


def test_without_home_the_log_folder_is_the_accounts_ros_home(foreign):
    """Under env -i the probe gets ROS_HOME = <the account's home>/.ros (or, that home not writable,
    /tmp/ros-<uid>), and does not restart (our own bootstrap set LD_LIBRARY_PATH)."""
    import pwd

    home = pwd.getpwuid(os.getuid()).pw_dir
    expected = os.path.join(home, ".ros") if os.access(home, os.W_OK) else f"/tmp/ros-{os.getuid()}"
    seen, starts, _, _ = run_probe(foreign, bare_environment(ros_environment()))
    assert starts == 1 and seen["ros_home"] == expected


# ---------------------------------------------------------------------------------------------- the rules


def make_library_folder(folder: Path, *names: str) -> Path:
    """``folder`` with empty files of these names."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        (folder / name).touch()
    return folder


def test_ros_library_dirs_are_the_site_folders_wheel_libraries_and_prefix_libs_with_ros_in_them(tmp_path):
    """A wheel venv: its lib (librcl.so) and its ros_*.libs; an apt-like prefix: its lib (a message package's
    type support); a site-packages without ROS, and entries that are not site folders: nothing."""
    wheels = make_library_folder(tmp_path / "venv" / "lib", "librcl.so")
    wheel_site = wheels / "python3.11" / "site-packages"
    libs = [make_library_folder(wheel_site / name, "libyaml-0-40b3dddf.so.2.0.5") for name in ("ros_rcl.libs",
                                                                                              "ros_fastrtps.libs")]
    apt = make_library_folder(tmp_path / "opt" / "ros" / "jazzy" / "lib", "libstd_msgs__rosidl_typesupport_c.so")
    apt_site = make_library_folder(apt / "python3.12" / "site-packages")
    plain = make_library_folder(tmp_path / "plain" / "lib", "libz.so")
    plain_site = make_library_folder(plain / "python3.11" / "site-packages")
    entries = [str(tmp_path / "repo"), str(wheel_site), str(plain_site), str(apt_site) + "/", str(wheel_site)]
    assert ros_library_dirs(entries) == [str(wheels), *sorted(map(str, libs)), str(apt)]


def test_library_path_puts_our_folders_first_and_keeps_the_rest_once_each(tmp_path):
    """Missing folder of ours: ours first, then the other entries in order, once each (a duplicate, a link to one
    of ours and empty entries dropped)."""
    ours = [str(make_library_folder(tmp_path / "venv" / "lib", "librcl.so")),
            str(make_library_folder(tmp_path / "venv" / "ros_rcl.libs", "libyaml-0-40b3dddf.so.2.0.5"))]
    other = str(make_library_folder(tmp_path / "other" / "lib", "librcl.so"))
    vendor = str(make_library_folder(tmp_path / "vendor" / "lib", "libogre.so"))
    link = tmp_path / "link"
    link.symlink_to(ours[1])
    current = os.pathsep.join([other, "", vendor, str(link), other, ""])
    assert library_path(current, ours) == os.pathsep.join([*ours, other, vendor])
    assert library_path("", ours) == os.pathsep.join(ours)


def test_library_path_is_left_alone_when_it_finds_our_libraries_first(tmp_path):
    """No change: ours in any order, or after folders holding none of our libraries' names (an apt Jazzy's
    setup.bash puts vendor folders before /opt/ros/jazzy/lib), or reached through a link. A change: another
    folder before ours with a library of the same name (another venv's lib, a second Fast DDS)."""
    jazzy = make_library_folder(tmp_path / "opt" / "ros" / "jazzy" / "lib", "librcl.so", "libfastrtps.so.2.14",
                                "libstd_msgs__rosidl_typesupport_c.so")
    jazzy_site = make_library_folder(jazzy / "python3.12" / "site-packages")
    vendor = make_library_folder(tmp_path / "opt" / "ros" / "jazzy" / "opt" / "gz_math_vendor" / "lib",
                                 "libgz-math7.so")
    ours = ros_library_dirs([str(jazzy_site)])
    assert ours == [str(jazzy)]
    for current in (f"{vendor}:{jazzy}", f"{jazzy}:{vendor}", f"{vendor}:{tmp_path}/opt/ros/jazzy/opt/../lib"):
        assert library_path(current, ours) is None, current
    wheel_libs = make_library_folder(tmp_path / "site" / "ros_rcl.libs", "libssl-60250281.so.1.1.1k")
    assert library_path(f"{wheel_libs}:{jazzy}", [str(jazzy), str(wheel_libs)]) is None
    fast_dds = make_library_folder(tmp_path / "usr" / "local" / "lib", "libfastrtps.so.2.14")
    assert library_path(f"{vendor}:{fast_dds}:{jazzy}", ours) == f"{jazzy}:{vendor}:{fast_dds}"


def test_ros_home_only_without_home_ros_home_and_ros_log_dir(tmp_path):
    """HOME, ROS_HOME or ROS_LOG_DIR set (not empty): nothing, nothing created. Otherwise <account home>/.ros,
    created; with no usable account home, <temp>/ros-<uid> (mode 700); a link there (someone else's trap) is
    refused, and then there is nothing to give."""
    account, temp, uid = make_library_folder(tmp_path / "home"), make_library_folder(tmp_path / "tmp"), os.getuid()
    for environ in ({"HOME": "/root"}, {"ROS_HOME": "/srv/ros"}, {"ROS_LOG_DIR": "/var/log/ros"},
                    {"HOME": "", "ROS_LOG_DIR": "/var/log/ros"}):
        assert ros_home(environ, account_home=str(account), temp_dir=str(temp), uid=uid) is None
    assert not any(account.iterdir()) and not any(temp.iterdir())
    for environ in ({}, {"HOME": "", "ROS_HOME": ""}):
        assert ros_home(environ, account_home=str(account), temp_dir=str(temp), uid=uid) == str(account / ".ros")
    assert (account / ".ros").is_dir()
    for missing in (None, str(tmp_path / "nonexistent")):
        folder = ros_home({}, account_home=missing, temp_dir=str(temp), uid=uid)
        assert folder == str(temp / f"ros-{uid}") and stat.S_IMODE(os.lstat(folder).st_mode) == 0o700
    trap_temp = make_library_folder(tmp_path / "trap")
    (trap_temp / f"ros-{uid}").symlink_to(make_library_folder(tmp_path / "elsewhere"))
    assert ros_home({}, account_home=None, temp_dir=str(trap_temp), uid=uid) is None
    assert not (tmp_path / "nonexistent").exists()

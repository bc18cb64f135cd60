"""What a node program sets in its own process before rclpy starts: how its lines look, and how fast DDS finds it.

- **Lines.** The nodes say everything through their rclpy logger (so that each line also reaches ``/rosout`` and
  the ROS log file). rcutils prints a logger's lines on stderr in the format of ``RCUTILS_CONSOLE_OUTPUT_FORMAT``
  (its default: ``[{severity}] [{time}] [{name}]: {message}``), read when rcutils first logs: the programs set
  ``{name}: {message}``, the form of every other program's lines, unless the user chose a format. A warning's or
  an error's text begins with ``warning:`` or ``error:``; on a terminal rcutils colours it by its severity.
- **Discovery and acknowledgements.** Fast DDS (the Jazzy default RMW) finds a new participant through the
  announcements the others send: a few when it starts, then one every 3 s. The first ones are often missed
  (measured on loopback: 3 s to discover an existing participant in about half of the starts), so a subscriber
  could take 3 s to find the simulator, and a second simulator could start before it finds the first. A reliable
  writer whose history is not full asks for acknowledgements (a heartbeat) every 3 s, so the node's wait for the
  last epochs' acknowledgements at the end of a short run took up to 3 s. The programs' participants announce
  themselves every :data:`ANNOUNCEMENT_PERIOD_S` and their writers send heartbeats every
  :data:`HEARTBEAT_PERIOD_S` instead (an XML profile, :data:`PROFILE`, pointed at by
  ``FASTRTPS_DEFAULT_PROFILES_FILE`` and written once per user under the temp folder), unless the user gives a
  profile file or another RMW.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from pathlib import Path

CONSOLE_FORMAT_VARIABLE = "RCUTILS_CONSOLE_OUTPUT_FORMAT"
CONSOLE_FORMAT = "{name}: {message}"
PROFILES_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"
RMW_VARIABLE = "RMW_IMPLEMENTATION"
FAST_DDS_RMW = "rmw_fastrtps_cpp"  # the default when RMW_IMPLEMENTATION is unset
ANNOUNCEMENT_PERIOD_S = 0.25
HEARTBEAT_PERIOD_S = 0.1
PROFILE = f"""\
<?xml version="1.0" encoding="UTF-8" ?>
<!-- inssim_ros.ros.node_process: announcements every {ANNOUNCEMENT_PERIOD_S:g} s, writers' heartbeats every
     {HEARTBEAT_PERIOD_S:g} s -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="inssim_ros_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>{round(ANNOUNCEMENT_PERIOD_S * 1e9)}</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="inssim_ros_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>{round(HEARTBEAT_PERIOD_S * 1e9)}</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""


def use_concise_console() -> None:
    """Print the loggers' console lines as ``name: message`` unless the environment names a format."""
    os.environ.setdefault(CONSOLE_FORMAT_VARIABLE, CONSOLE_FORMAT)


def logged_line(line: str, program: str) -> str | None:
    """The message of a console line ``[namespace.]program: message`` of ``program``'s logger, else None."""
    name, separator, message = line.partition(": ")
    return message if separator and name.rsplit(".", 1)[-1] == program else None


def participant_profile_file() -> Path:
    """The profile file (written if missing: a per-user folder under the temp folder, named by its content)."""
    folder = Path(tempfile.gettempdir()) / f"inssim_ros-{os.getuid()}"
    digest = hashlib.sha256(PROFILE.encode()).hexdigest()[:12]
    path = folder / f"fastdds-profile-{digest}.xml"
    if not path.is_file():
        folder.mkdir(mode=0o700, exist_ok=True)
        scratch = path.with_suffix(f".{os.getpid()}.tmp")
        scratch.write_text(PROFILE)
        os.replace(scratch, path)
    return path


def use_fast_discovery() -> None:
    """Use :data:`PROFILE` unless the user gives a profile file or an RMW other than Fast DDS (or the
    temp folder cannot be written: then Fast DDS's defaults)."""
    if os.environ.get(PROFILES_VARIABLE) or os.environ.get(RMW_VARIABLE, FAST_DDS_RMW) != FAST_DDS_RMW:
        return
    with contextlib.suppress(OSError):
        os.environ[PROFILES_VARIABLE] = str(participant_profile_file())


def prepare_node_process() -> None:
    """Both settings (module docstring); call before any rclpy call (the first one initializes rcutils logging)."""
    use_concise_console()
    use_fast_discovery()

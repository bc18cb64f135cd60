"""Start the simulator from a Python script or a filter's test harness (no ``ros2 launch`` needed).

In-process, beside your own nodes::

    rclpy.init()
    node = create_simulator_node(scenario="my.yaml", realtime_factor=1.0)
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node); executor.add_node(my_filter)
    node.start()
    while not node.finished.is_set():
        executor.spin_once(timeout_sec=0.1)

As a separate process that a ``with`` block starts and stops::

    with SimulatorProcess(scenario="my.yaml", wait_for_subscribers=1) as simulator:
        ...  # subscribe; the simulator starts once your IMU subscription is matched
        simulator.wait(timeout_s=60)   # or leave the block: SIGINT, then a clean exit
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import TracebackType

from rclpy.context import Context
from rclpy.parameter import Parameter

from inssim_ros.ros.node import NODE_NAME, READY_LINE, SimulatorNode

STARTUP_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 10.0


def create_simulator_node(*, context: Context | None = None, **parameters: object) -> SimulatorNode:
    """A :class:`SimulatorNode` with these parameters (``rclpy.init()`` first; ``context`` as for any node);
    call ``start()`` to publish. Raises :class:`~inssim_ros.ros.node.ConfigurationError` for bad ones."""
    return SimulatorNode(parameter_overrides=[Parameter(name, value=value) for name, value in parameters.items()],
                         context=context)


def _ros_value(value: object) -> str:
    """A parameter value as ``-p name:=value`` needs it (YAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def node_command(**parameters: object) -> list[str]:
    """The command line that runs ``inssim_node`` with these parameters (this interpreter, no PATH needed)."""
    command = [sys.executable, "-m", "inssim_ros.process", NODE_NAME]
    if parameters:
        command.append("--ros-args")
        for name, value in parameters.items():
            command += ["-p", f"{name}:={_ros_value(value)}"]
    return command


class SimulatorProcess:
    """``inssim_node`` in a child process for the duration of a ``with`` block.

    Entering starts it and waits until it says where it publishes; leaving stops it with SIGINT (then
    SIGKILL if it does not exit within :data:`STOP_TIMEOUT_S`). ``env`` adds environment variables
    (``ROS_DOMAIN_ID``, ...). ``output`` collects its stdout lines; ``ready_time_ns`` is the wall time
    (``time.time_ns()``) at which its "publishing" line was read.
    """

    def __init__(self, *, env: dict[str, str] | None = None, cwd: str | Path | None = None,
                 **parameters: object) -> None:
        self.command = node_command(**parameters)
        self.env = {**os.environ, **(env or {})}
        self.cwd = cwd
        self.process: subprocess.Popen | None = None
        self.output: list[str] = []
        self.stderr = ""
        self._ready = threading.Event()
        self.ready_time_ns: int | None = None

    def __enter__(self) -> SimulatorProcess:
        self.process = subprocess.Popen(self.command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                        env=self.env, cwd=self.cwd)
        threading.Thread(target=self._read_stdout, daemon=True).start()
        threading.Thread(target=self._read_stderr, daemon=True).start()
        ready = f"{NODE_NAME}: {READY_LINE}"
        started = time.monotonic()
        while not self._ready.wait(0.05):
            if self.process.poll() is not None:
                self.process.wait()
                raise RuntimeError(f"inssim_node exited with status {self.process.returncode} before publishing: "
                                   f"{self.stderr.strip() or ' '.join(self.output)}")
            if time.monotonic() - started > STARTUP_TIMEOUT_S:
                self.stop()
                raise TimeoutError(f"inssim_node did not start within {STARTUP_TIMEOUT_S:g} s")
        assert self.output[0].startswith(ready)
        return self

    def _read_stdout(self) -> None:
        for line in self.process.stdout:
            self.output.append(line.rstrip("\n"))
            if line.startswith(f"{NODE_NAME}: {READY_LINE}"):
                self.ready_time_ns = time.time_ns()
                self._ready.set()

    def _read_stderr(self) -> None:
        self.stderr = self.process.stderr.read()

    def wait(self, timeout_s: float | None = None) -> int:
        """Wait for the scenario to end; the exit status."""
        return self.process.wait(timeout_s)

    def stop(self) -> int:
        """SIGINT, then SIGKILL after :data:`STOP_TIMEOUT_S`; the exit status."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self.process.returncode

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.stop()

"""ament_python package definition (as `ros2 pkg create --build-type ament_python` lays it out)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "inssim_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/config/scenarios", glob("config/scenarios/*.yaml")),
        ("share/" + package_name + "/config/trajectories", glob("config/trajectories/*")),
        ("share/" + package_name + "/config/campaigns", glob("config/campaigns/*.yaml")),
    ],
    # What pip installs for a pip user; the ROS packages (rclpy, the message packages) come from ROS itself.
    # polars (text files at library speed) and pyarrow (Parquet) have no rosdep key: without them the package
    # still works (Python's formatter, with a note; --format parquet refused), see docs/design.md.
    install_requires=["setuptools", "numpy", "numba", "pyyaml", "rosbags>=0.10.9", "matplotlib", "polars", "pyarrow"],
    zip_safe=True,
    maintainer="inssim_ros developers",
    maintainer_email="inssim-ros@example.com",
    description="GNSS/INS simulator with exact strapdown truth, sensor errors, ROS 2 topics and rosbag2 output.",
    license="Apache-2.0",
    # inssim_campaign's engine and table format: pip only (no rosdep key of Jazzy on noble; docs/campaigns.md)
    # the magnetometer's IGRF model: pip only (no rosdep key)
    extras_require={"test": ["pytest"], "campaign": ["dask[distributed]", "pyarrow"], "magnetometer": ["ppigrf"]},
    entry_points={
        "console_scripts": [
            # Through inssim_ros.process: signals are handled before the program's heavy imports.
            "inssim_export = inssim_ros.process:export",
            "inssim_allan = inssim_ros.process:allan",
            "inssim_node = inssim_ros.process:node",
            "inssim_bag = inssim_ros.process:bag",
            "inssim_report = inssim_ros.process:report",
            "inssim_evaluate = inssim_ros.process:evaluate",
            "inssim_filter = inssim_ros.process:filter_",
            "inssim_validate = inssim_ros.process:validate",
            "inssim_filter_node = inssim_ros.process:filter_node",
            "inssim_campaign = inssim_ros.process:campaign",
        ],
    },
)

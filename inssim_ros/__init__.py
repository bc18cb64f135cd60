"""inssim_ros: a GNSS/INS simulator for ROS 2 (Jazzy).

Naming contract (used everywhere in the package)
------------------------------------------------
- Frames: ``n`` navigation (North-East-Down), ``e`` Earth (ECEF, WGS84),
  ``i`` inertial, ``b`` IMU (Forward-Right-Down), ``v`` vehicle (FRD).
  ROS frames (ENU, FLU) appear only in :mod:`inssim_ros.ros`.
- A vector's frame is its suffix: ``velocity_n`` is v in n, ``dtheta_b`` an
  increment in b.
- A rotation "from b to n" is ``mat_nb`` (DCM ``C_b^n``, ``v_n = mat_nb @ v_b``)
  or ``quat_nb`` (quaternion ``q_b^n``, scalar first).
- The mechanization calls the body it integrates b. The truth integrates the
  vehicle, so its increments are ``dtheta_v``/``dvel_v`` and its ``quat_nb`` is
  the vehicle's attitude; the sample stream turns them into the IMU frame b.
- SI units inside (rad, m, s, m/s, m/s^2, rad/s); a name carrying another
  unit says so (``lat_deg``, ``rate_hz``). Arrays of samples are ``(n, 3)``
  or ``(n, 4)``, one row per epoch.

Layout: :mod:`inssim_ros.core` computes everything with numpy/numba and never
imports rclpy (by concern: ``nav``, ``sensors``, ``filter``, ``scenario``,
``truth``, and the sample stream on top); :mod:`inssim_ros.ros` converts to
messages; :mod:`inssim_ros.cli` holds the command-line programs.
"""

__version__ = "0.1.0"

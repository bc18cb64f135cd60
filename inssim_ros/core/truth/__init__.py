"""Truth streams: the true motion and IMU from motion segments or from a trajectory file (exact inverse
mechanization), and a stream recorded once for replays."""

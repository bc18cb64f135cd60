"""The reference GNSS/INS filter (an error-state EKF over the mechanization)."""

"""The physics the estimators compute with: the Earth's rate, the rotation axis' tilt, the gyro's
noise and its simulation-free dwell statistics."""

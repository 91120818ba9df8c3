"""Sliding-mode controllers (numpy only): one composable controller, thesis laws as factories."""

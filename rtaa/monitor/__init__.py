"""Runtime monitors: the successor-safe monitor and the baselines it is compared with."""

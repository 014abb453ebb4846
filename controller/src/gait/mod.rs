//! Gait scheduling, swing trajectories and footholds (being written).

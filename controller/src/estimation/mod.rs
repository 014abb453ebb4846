//! Base state estimation (being written).

//! The run report of a LocoMan log (being moved here from the sim-bridge).

//! Operator input for the LocoMan controller (being moved here from the controller crate).

//! Helpers shared by the tests and benchmarks of the workspace (being gathered here).

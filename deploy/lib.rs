//! The Debian package of the stack (work in progress).

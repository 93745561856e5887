//! hexapod-remote (work in progress).

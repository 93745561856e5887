//! hexapod-tests (work in progress).

//! hexapod-gait (work in progress).

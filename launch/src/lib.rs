//! hexapod-launch (work in progress).

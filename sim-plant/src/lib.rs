//! hexapod-sim-plant (work in progress).

//! hexapod-servo-bus (work in progress).

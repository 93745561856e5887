//! hexapod-recorder (work in progress).

//! hexapod-live: the stack served live to Foxglove (work in progress).

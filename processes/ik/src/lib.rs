//! hexapod-ik (work in progress).

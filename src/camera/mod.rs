//! camera (in progress)

//! Validation (in progress)

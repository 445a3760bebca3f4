//! JSBSim coupled in-process through a thin `extern "C"` shim that catches every
//! C++ exception, with a safe Rust API that yields SI aircraft motion.
//!
//! The implementation lands with issue 5; this crate holds only its doc until then.

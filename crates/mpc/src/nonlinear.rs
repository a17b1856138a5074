//! NMPC placeholder (filled in below).
/// Nonlinear cf-MPC.
pub struct NonlinearMpc;

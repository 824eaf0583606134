//! hopperd library (being built).

//! The controllers as used in a loop: FF, EFL, FF+EFL (eq. 16), saturation.

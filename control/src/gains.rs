//! EFL gains from (omega_n, zeta, p3, p4), eq. (15).

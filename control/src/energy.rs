//! Energy bookkeeping of a stance: the AED of eqs. (7)-(8).

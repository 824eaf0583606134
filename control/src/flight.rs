//! Flight maps: apex to touchdown state, lift-off velocity to next apex.

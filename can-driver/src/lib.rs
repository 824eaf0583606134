//! CanBus trait, transports and the CANSimple codec.

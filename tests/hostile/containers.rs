//! Hostile DDS and KTX2 files.

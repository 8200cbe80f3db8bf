//! Reading and writing maps (in progress).

//! Hand descriptions (being written).

//! Toy envs for learning tests (being written).

//! `controller`: input → control signal → trajectory and actions → network → pose.

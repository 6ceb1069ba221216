//! Transport schemes.

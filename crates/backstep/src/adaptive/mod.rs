//! Swapping filters and projected update laws (SPEC §3).

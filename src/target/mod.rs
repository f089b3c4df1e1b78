//! Mission targeting problems: TLI and mid-course (seed-000).

pub mod tli;
